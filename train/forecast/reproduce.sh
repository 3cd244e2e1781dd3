#!/usr/bin/env bash
# Reproduces every shipped forecasting model, figure and results table from
# scratch: data sets from the project's CLI, calibration, the experiments of
# thesis section 5.3.2, export to static/models/. Seeded; see train/README.md.
#
#   bash train/forecast/reproduce.sh            # from the repository root
#
# Environment: BUDGET (seconds of training per run, default 420), JOBS
# (simulation threads, default 2), VENV (Python venv, created when missing),
# CARGO_TARGET_DIR (where the CLI is built), DATA (default data/forecast),
# DESIGN2=skip (leave design 2 to train/reproduce.sh, which trains the gate
# it needs first).
set -euo pipefail

ROOT=$(cd "$(dirname "$0")/../.." && pwd)
cd "$ROOT"
BUDGET=${BUDGET:-420}
JOBS=${JOBS:-2}
DATA=${DATA:-$ROOT/data/forecast}
VENV=${VENV:-$HOME/.cache/usar/venv-train}
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-$HOME/.cache/usar/target-train}
RESULTS=$ROOT/train/forecast/results
CONFIG=$ROOT/train/forecast/configs/human-standin.json
USAR=$CARGO_TARGET_DIR/release/usar
MISSION=saturn-a

# Seeds of every set (parent seed of episode 0; episode k uses seed + k).
SEED_DH=1000        # D_h: 12 missions of the human stand-in config
SEED_DVH=2000       # D_vh: 32 more missions of it
SEED_DEFAULT=5000   # 100 missions of the default agents (calibration "before")
SEED_CALIBRATE=7000 # the search in `usar calibrate`
SEED_DF=100000      # D_f: 3000 missions of the calibrated agents
SEED_TRAIN=1        # torch and numpy

source "$ROOT/train/common.sh"
stamp() { stamp_as reproduce "$*"; }
ensure_venv "torch, onnx, onnxruntime, scipy, matplotlib"
lap python

stamp "building the CLI (cargo build --release -p usar)"
cargo build --release -q -p usar
lap build

mkdir -p "$DATA" "$RESULTS"
rm -rf "$DATA/logs"
stamp "D_h, D_vh: human stand-in config ($CONFIG), $MISSION, full building, full mission"
"$USAR" generate --mission $MISSION --episodes 12 --seed $SEED_DH --jobs "$JOBS" \
    --params "$CONFIG" --out "$DATA/logs/dh"
"$USAR" generate --mission $MISSION --episodes 32 --seed $SEED_DVH --jobs "$JOBS" \
    --params "$CONFIG" --out "$DATA/logs/dvh"
"$USAR" features "$DATA/logs/dh" --out "$DATA/dh.npz" --every 40 --jobs "$JOBS"
"$USAR" features "$DATA/logs/dvh" --out "$DATA/dvh.npz" --every 40 --jobs "$JOBS"
stamp "default agents (before calibration): 100 missions"
"$USAR" generate --mission $MISSION --episodes 100 --seed $SEED_DEFAULT --jobs "$JOBS" \
    --features "$DATA/default.npz" --every 40
lap small_sets

stamp "usar calibrate --target D_h (coordinate search, 40 candidates x 24 missions)"
"$USAR" calibrate --target "$DATA/logs/dh" --out "$DATA/calibrated-params.json" \
    --seed $SEED_CALIBRATE --jobs "$JOBS" ${CALIBRATE_ARGS:-}
cp "$DATA/calibrated-params.json" "$RESULTS/calibrated-params.json"
cp "$DATA/calibrated-params.report.json" "$RESULTS/calibrate-report.json"
lap calibrate

stamp "D_f: 3000 missions of the calibrated agents, features only (no logs)"
"$USAR" generate --mission $MISSION --episodes 3000 --seed $SEED_DF --jobs "$JOBS" \
    --params "$DATA/calibrated-params.json" --features "$DATA/df.npz" --every 40
lap df

cd "$ROOT/train"
stamp "calibration distances and histograms"
"$PY" -m forecast.calibration --target "$DATA/dh.npz" --before "$DATA/default.npz" \
    --after "$DATA/df.npz" --holdout "$DATA/dvh.npz" \
    --report "$RESULTS/calibrate-report.json" --report-png forecast/figures/calibration-statistics.png \
    --json "$RESULTS/calibration.json" --png forecast/figures/calibration.png
lap distances

stamp "design 1: D_h | D_f -> D_vh, $BUDGET s per run"
"$PY" -m forecast.experiments design1 --data "$DATA" --budget "$BUDGET" --seed $SEED_TRAIN
lap design1

stamp "export the shipped models (transformers trained on D_f)"
NOTE="D_f: 3000 Saturn A missions of planning agents calibrated to D_h (12 missions of a human stand-in behaviour config; no human data yet); validated on D_vh (32 missions of that config)"
for kind in long short; do
    "$PY" -m forecast.export --run "forecast/runs/design1/$kind-transformer-df" --name "forecast-$kind" \
        --out "$ROOT/static/models" --val "$DATA/dvh.npz" --data "$NOTE"
done
lap export

if [ "${DESIGN2:-}" = skip ]; then
    stamp "design 2 left to the caller (DESIGN2=skip)"
elif [ -f "$ROOT/static/models/advisor-gate.onnx" ]; then
    stamp "design 2 (train/forecast/design2.sh): D_vi with the shipped gate"
    USAR="$USAR" BUDGET="$BUDGET" JOBS="$JOBS" DATA="$DATA" VENV="$VENV" bash "$ROOT/train/forecast/design2.sh"
else
    stamp "design 2 skipped: no advisor gate yet (train/advisor/reproduce.sh, or train/reproduce.sh for all)"
fi
lap design2

TOTAL=$(( $(date +%s) - START ))
{
    echo "{"
    for k in python build small_sets calibrate df distances design1 export design2; do
        echo "  \"${k}_done_at_s\": ${T[$k]},"
    done
    echo "  \"budget_s\": $BUDGET, \"jobs\": $JOBS, \"total_s\": $TOTAL,"
    echo "  \"seeds\": {\"dh\": $SEED_DH, \"dvh\": $SEED_DVH, \"default\": $SEED_DEFAULT, \"calibrate\": $SEED_CALIBRATE, \"df\": $SEED_DF, \"train\": $SEED_TRAIN},"
    echo "  \"finished\": \"$(date -u +%Y-%m-%dT%H:%M:%SZ)\", \"nproc\": $(nproc)"
    echo "}"
} > "$RESULTS/reproduce.json"
stamp "done in $TOTAL s (timings in train/forecast/results/reproduce.json)"
