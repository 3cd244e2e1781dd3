#!/usr/bin/env bash
# Reproduces the graph-MARL figures of docs/learning.md from scratch: the
# thesis's graph-attention actor-critic, CommNet, G2ANet and the two
# ablations on left, middle and right, optionally the method on the full
# building and QMix and VDN from BenchMARL, the greedy and random
# baselines, then the figures.
# Seeds come from the OS entropy and are written into every run's
# metrics.json and into results/marl-runs.json.
#
#   bash train/marl/reproduce.sh                 # from the repository root
#
# Environment: STEPS (joint env steps of the gat and gat-nocomm runs,
# default 25000), STEPS_OTHERS (of gat-onehot, CommNet and G2ANet, default
# 15000), EVAL_EVERY (default 5000), FULL (run: also the method and
# CommNet on the full 79-node building, FULL_STEPS steps, default 60000), JOBS (runs in parallel, default 3), VENV, CARGO_TARGET_DIR, USAR (the CLI, for the
# greedy baseline; built when missing), QMIX (run: also QMix and VDN from BenchMARL,
# about 15 frames/s here, so off by default; see docs/learning.md),
# QMIX_FRAMES (frames per QMix/VDN run, default 20000).
set -euo pipefail

ROOT=$(cd "$(dirname "$0")/../.." && pwd)
cd "$ROOT"
STEPS=${STEPS:-25000}
STEPS_OTHERS=${STEPS_OTHERS:-15000}
EVAL_EVERY=${EVAL_EVERY:-5000}
FULL=${FULL:-skip}
FULL_STEPS=${FULL_STEPS:-60000}
JOBS=${JOBS:-3}
VENV=${VENV:-$HOME/.cache/usar/venv-train}
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-$HOME/.cache/usar/target-train}
USAR=${USAR:-$CARGO_TARGET_DIR/release/usar}
QMIX=${QMIX:-skip}
QMIX_FRAMES=${QMIX_FRAMES:-20000}
RUNS=$ROOT/train/marl/runs
RESULTS=$ROOT/train/marl/results
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1

source "$ROOT/train/common.sh"
stamp() { stamp_as marl "$*"; }
ensure_venv "torch, onnx, onnxruntime"
# The learning pipelines' extra packages and the usar package itself (built
# from python/ with maturin, release).
if ! "$PY" -c "import torch_geometric, pettingzoo, benchmarl" 2>/dev/null; then
    "$VENV/bin/pip" install -q -r train/marl/requirements.txt
fi
if ! "$PY" -c "import usar" 2>/dev/null; then
    (cd python && VIRTUAL_ENV=$VENV CARGO_TARGET_DIR=$HOME/.cache/usar/target-py "$VENV/bin/maturin" develop --release -q)
fi
lap python

mkdir -p "$RUNS" "$RESULTS"
stamp "training: $STEPS joint steps (gat, gat-nocomm), $STEPS_OTHERS (gat-onehot, commnet, g2anet), $JOBS at a time"
{
    for m in gat gat-nocomm; do
        for r in left middle right; do echo "$r $m $STEPS"; done
    done
    for m in gat-onehot commnet g2anet; do
        for r in left middle right; do echo "$r $m $STEPS_OTHERS"; done
    done
    if [ "$FULL" != skip ]; then echo "full gat $FULL_STEPS"; echo "full commnet $FULL_STEPS"; fi
} | (cd train && xargs -P "$JOBS" -L 1 bash -c \
    'nice -n 15 "$0" -W ignore -m marl.train --region "$1" --method "$2" --steps "$3" --eval-every '"$EVAL_EVERY"' --out marl/runs/"$1"-"$2" > marl/runs/"$1"-"$2".log 2>&1 && tail -1 marl/runs/"$1"-"$2".log' "$PY")
lap train

if [ "$QMIX" != skip ]; then
    stamp "QMix and VDN (BenchMARL) on the PettingZoo GraphEnv, $QMIX_FRAMES frames each"
    for algo in qmix vdn; do
        for r in left middle right; do echo "$r $algo"; done
    done | (cd train && xargs -P "$JOBS" -L 1 bash -c \
        'nice -n 15 "$0" -W ignore -m marl.qmix --region "$1" --algorithm "$2" --frames '"$QMIX_FRAMES"' --out marl/runs/"$1"-"$2" > marl/runs/"$1"-"$2".log 2>&1; tail -1 marl/runs/"$1"-"$2".log' "$PY")
fi
lap qmix

if [ ! -x "$USAR" ]; then
    stamp "building the CLI (cargo build --release -p usar)"
    cargo build --release -q -p usar
fi
stamp "greedy and random baselines (usar graph baselines, 100 episodes)"
BSEED=$("$PY" -c "import secrets; print(secrets.randbits(62))")
"$USAR" graph baselines --episodes 100 --seed "$BSEED" --json > "$RESULTS/baselines.json"
lap baselines

stamp "figures"
(cd train && "$PY" -m marl.plots --runs marl/runs --results marl/results --figures marl/figures)
lap plots

TOTAL=$(( $(date +%s) - START ))
{
    echo "{"
    for k in python train qmix baselines plots; do echo "  \"${k}_done_at_s\": ${T[$k]},"; done
    echo "  \"total_s\": $TOTAL, \"steps_per_run\": $STEPS, \"qmix_frames\": $QMIX_FRAMES, \"jobs\": $JOBS,"
    echo "  \"finished\": \"$(date -u +%Y-%m-%dT%H:%M:%SZ)\", \"nproc\": $(nproc)"
    echo "}"
} > "$RESULTS/reproduce.json"
stamp "done in $TOTAL s (train/marl/results/reproduce.json)"
