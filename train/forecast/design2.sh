#!/usr/bin/env bash
# The thesis's second design (section 5.3.2, figures 5.8 and 5.9) on D_vi:
# 184 Saturn A missions of the human stand-in config played with the advisor
# on (its rules, gated by static/models/advisor-gate.onnx), then the four
# runs of `forecast.experiments design2`. Needs the forecasting sets of
# reproduce.sh (D_vh, D_f) and the shipped gate (train/advisor/reproduce.sh).
#
#   bash train/forecast/design2.sh             # from the repository root
#
# Environment: as reproduce.sh (BUDGET, JOBS, VENV, CARGO_TARGET_DIR, DATA);
# USAR (the CLI to run, default the release build there).
set -euo pipefail

ROOT=$(cd "$(dirname "$0")/../.." && pwd)
cd "$ROOT"
BUDGET=${BUDGET:-420}
JOBS=${JOBS:-2}
DATA=${DATA:-$ROOT/data/forecast}
VENV=${VENV:-$HOME/.cache/usar/venv-train}
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-$HOME/.cache/usar/target-train}
USAR=${USAR:-$CARGO_TARGET_DIR/release/usar}
CONFIG=$ROOT/train/forecast/configs/human-standin.json
RESULTS=$ROOT/train/forecast/results
SEED_DVI=3000   # D_vi: episode k uses seed 3000 + k
SEED_TRAIN=1

source "$ROOT/train/common.sh"
stamp() { stamp_as design2 "$*"; }
ensure_venv "torch, onnx, onnxruntime, scipy, matplotlib"
for f in "$DATA/dvh.npz" "$DATA/df.npz" static/models/advisor-gate.onnx; do
    [ -f "$f" ] || { echo "design2: $f is missing (run train/forecast/reproduce.sh and train/advisor/reproduce.sh first)" >&2; exit 1; }
done
[ -x "$USAR" ] || cargo build --release -q -p usar

stamp "D_vi: 184 advised missions (advisor on), seeds $SEED_DVI-$((SEED_DVI + 183))"
rm -rf "$DATA/logs/dvi"
"$USAR" generate --mission saturn-a --episodes 184 --seed $SEED_DVI --jobs "$JOBS" \
    --params "$CONFIG" --advisor on --out "$DATA/logs/dvi" --features "$DATA/dvi.npz" --every 40
DVI_S=$(( $(date +%s) - START ))

cd "$ROOT/train"
stamp "design 2: D_vh | D_vh+D_f -> D_vi, $BUDGET s per run"
"$PY" -m forecast.experiments design2 --data "$DATA" --budget "$BUDGET" --seed $SEED_TRAIN
TOTAL=$(( $(date +%s) - START ))
cat > "$RESULTS/design2-reproduce.json" <<JSON
{
  "dvi_done_at_s": $DVI_S,
  "total_s": $TOTAL,
  "budget_s": $BUDGET, "jobs": $JOBS,
  "seeds": {"dvi": $SEED_DVI, "train": $SEED_TRAIN},
  "finished": "$(date -u +%Y-%m-%dT%H:%M:%SZ)", "nproc": $(nproc)
}
JSON
stamp "done in $TOTAL s"
