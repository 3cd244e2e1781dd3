#!/usr/bin/env bash
# Reproduces the advisor's shipped gate from scratch: the training data from
# the project's CLI (`usar advisor data`), training, export to static/models/.
# Seeded; see train/advisor/README.md.
#
#   bash train/advisor/reproduce.sh            # from the repository root
#
# Environment: JOBS (simulation threads, default 2), VENV (Python venv,
# created when missing), CARGO_TARGET_DIR (where the CLI is built), DATA
# (default data/advisor).
set -euo pipefail

ROOT=$(cd "$(dirname "$0")/../.." && pwd)
cd "$ROOT"
JOBS=${JOBS:-2}
DATA=${DATA:-$ROOT/data/advisor}
VENV=${VENV:-$HOME/.cache/usar/venv-train}
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-$HOME/.cache/usar/target-train}
RESULTS=$ROOT/train/advisor/results
USAR=$CARGO_TARGET_DIR/release/usar

SEED_DATA=9000  # parent seed of the rollout episodes
SEED_TRAIN=1    # torch and shuffling
SEED_SPLIT=0    # which episodes are held out for validation

source "$ROOT/train/common.sh"
stamp() { stamp_as reproduce "$*"; }
ensure_venv "torch, onnx, onnxruntime"
lap python

stamp "building the CLI (cargo build --release -p usar)"
cargo build --release -q -p usar
lap build

mkdir -p "$DATA" "$RESULTS"
stamp "training data: usar advisor data (Saturn A-D, --episodes 6, 3 continuations, seed $SEED_DATA)"
"$USAR" advisor data --missions saturn-a,saturn-b,saturn-c,saturn-d --episodes 6 --seed $SEED_DATA \
    --continuations 3 --jobs "$JOBS" --out "$DATA/gate.npz"
lap data

cd "$ROOT/train"
stamp "training the gate (seed $SEED_TRAIN, split seed $SEED_SPLIT)"
"$PY" -m advisor.train --data "$DATA/gate.npz" --out advisor/runs/gate --results "$RESULTS" \
    --seed $SEED_TRAIN --split-seed $SEED_SPLIT
lap train

stamp "export to static/models/advisor-gate.{onnx,json,golden.json}"
"$PY" -W ignore::DeprecationWarning -m advisor.export --run advisor/runs/gate --data "$DATA/gate.npz" \
    --name advisor-gate --out "$ROOT/static/models"
lap export

TOTAL=$(( $(date +%s) - START ))
{
    echo "{"
    for k in python build data train export; do
        echo "  \"${k}_done_at_s\": ${T[$k]},"
    done
    echo "  \"total_s\": $TOTAL,"
    echo "  \"seeds\": {\"data\": $SEED_DATA, \"train\": $SEED_TRAIN, \"split\": $SEED_SPLIT},"
    echo "  \"finished\": \"$(date -u +%Y-%m-%dT%H:%M:%SZ)\", \"nproc\": $(nproc)"
    echo "}"
} > "$RESULTS/reproduce.json"
stamp "done in $TOTAL s (timings in train/advisor/results/reproduce.json)"
