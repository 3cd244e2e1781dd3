#!/usr/bin/env bash
# Reproduces the grid experiments of docs/learning.md from scratch: expert
# trajectories per configuration from the planning agents (`usar
# generate`, top-left region, the thesis's four configurations), behaviour
# cloning, online RL with the same network, BC fine-tuned by online RL,
# figures 5.4 and 5.5, and the export of the best policy to
# static/models/teammate-grid-top-left.{onnx,json,golden.json}.
# Seeds come from the OS entropy and are written into every run's
# metrics.json and the dataset's manifest.
#
#   bash train/il/reproduce.sh                   # from the repository root
#
# Environment: EPISODES (expert episodes per configuration, default 150;
# the thesis used 2000), BC (behaviour-cloning updates of 200 samples,
# default 150), BC_LONG (CONFIG:UPDATES of the behaviour cloning continued
# from that policy, kind bc-long, Adam 1e-3 decayed to BC_LR_END 1e-4,
# evaluated every BC_LONG_EVAL 500 updates; default "all:6000
# fixed-soft:6000"), RL (joint env steps of online RL, default
# 10000), FT (of the BC policy's fine-tuning by online RL, default 2500),
# JOBS (configurations in parallel, default 4), VENV, CARGO_TARGET_DIR,
# USAR (the CLI; built when missing), DATA (datasets, default
# ~/.cache/usar/learn/il-data; not committed), EXPORT (default run: export
# the best policy, by final evaluation M1, then evacuated victims, then
# validation accuracy, to static/models, after evaluating it on
# EVAL_EPISODES fresh episodes, default 50, sampled and greedy; skip: do not).
set -euo pipefail

ROOT=$(cd "$(dirname "$0")/../.." && pwd)
cd "$ROOT"
EPISODES=${EPISODES:-150}
BC=${BC:-150}
BC_LONG=${BC_LONG:-all:6000 fixed-soft:6000}
BC_LONG_EVAL=${BC_LONG_EVAL:-500}
BC_LR_END=${BC_LR_END:-1e-4}
RL=${RL:-10000}
FT=${FT:-2500}
JOBS=${JOBS:-4}
VENV=${VENV:-$HOME/.cache/usar/venv-train}
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-$HOME/.cache/usar/target-train}
USAR=${USAR:-$CARGO_TARGET_DIR/release/usar}
DATA=${DATA:-$HOME/.cache/usar/learn/il-data}
EXPORT=${EXPORT:-run}
EVAL_EPISODES=${EVAL_EPISODES:-50}
CONFIGS="fixed-hard fixed-soft victims all"
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1

source "$ROOT/train/common.sh"
stamp() { stamp_as il "$*"; }
ensure_venv "torch, onnx, onnxruntime"
if ! "$PY" -c "import pettingzoo" 2>/dev/null; then
    "$VENV/bin/pip" install -q -r train/marl/requirements.txt
fi
if ! "$PY" -c "import usar" 2>/dev/null; then
    (cd python && VIRTUAL_ENV=$VENV CARGO_TARGET_DIR=$HOME/.cache/usar/target-py "$VENV/bin/maturin" develop --release -q)
fi
lap python

if [ ! -x "$USAR" ]; then
    stamp "building the CLI (cargo build --release -p usar)"
    cargo build --release -q -p usar
fi
lap build

cd "$ROOT/train"
mkdir -p il/runs il/results "$DATA"
# One lane per configuration, JOBS at a time: expert data, behaviour cloning,
# online RL from scratch, then BC fine-tuned by online RL (B.4).
export PY USAR DATA EPISODES BC BC_LONG BC_LONG_EVAL BC_LR_END RL FT
lane() {
    c=$1
    log=il/runs/$c.log
    {
        echo "[$c] expert data: $EPISODES episodes (usar generate)"
        nice -n 15 "$PY" -m il.data --usar "$USAR" --config "$c" --episodes "$EPISODES" --out "$DATA"
        echo "[$c] behaviour cloning: $BC updates"
        nice -n 15 "$PY" -m il.bc --data "$DATA" --config "$c" --updates "$BC" --eval-every $((BC / 2)) --out il/runs/bc-$c
        n=$(for e in $BC_LONG; do if [ "${e%%:*}" = "$c" ]; then echo "${e#*:}"; fi; done)
        if [ -n "$n" ] && [ "$n" -gt 0 ]; then
            echo "[$c] behaviour cloning continued: $n updates"
            nice -n 15 "$PY" -m il.bc --data "$DATA" --config "$c" --updates "$n" --eval-every "$BC_LONG_EVAL" \
                --lr-end "$BC_LR_END" --init il/runs/bc-$c/model.pt --kind bc-long --out il/runs/bc-long-$c
        fi
        echo "[$c] online RL: $RL joint steps"
        nice -n 15 "$PY" -m il.rl --config "$c" --steps "$RL" --eval-every $((RL / 4)) --out il/runs/rl-$c
        echo "[$c] BC + online RL fine-tuning: $FT joint steps"
        nice -n 15 "$PY" -m il.rl --config "$c" --steps "$FT" --eval-every $((FT / 2)) --init il/runs/bc-$c/model.pt \
            --critic-warmup 10 --out il/runs/ft-$c
    } > "$log" 2>&1
    grep "done:" "$log"
}
export -f lane
stamp "four configurations, $JOBS at a time: $EPISODES expert episodes, $BC BC updates (then continued: $BC_LONG), $RL RL joint steps each"
echo $CONFIGS | tr ' ' '\n' | xargs -P "$JOBS" -I{} bash -c 'lane {}'
lap data
lap bc
lap rl

stamp "figures"
"$PY" -m il.plots --runs il/runs --data "$DATA" --results il/results --figures il/figures
lap plots

if [ "$EXPORT" != skip ]; then
    # The policy with the highest final evaluation M1 over every run; ties by
    # evacuated victims, then validation accuracy (online RL has none).
    BEST=$("$PY" -c "
import json, pathlib
runs = [json.loads(p.read_text()) | {'dir': str(p.parent)} for p in sorted(pathlib.Path('il/runs').glob('*/metrics.json'))]
key = lambda m: (m['evals'][-1]['m1']['mean'], m['evals'][-1]['evacuated']['mean'], m['evals'][-1].get('val_acc', -1.0))
print(max(runs, key=key)['dir'])")
    # The continued BC runs and the best policy, on more episodes.
    for run in $(ls -d il/runs/bc-long-* 2>/dev/null | grep -v '\.log$'; echo "$BEST"); do echo "$run"; done | sort -u | while read -r run; do
        stamp "evaluation of $run: $EVAL_EPISODES episodes, sampled and greedy"
        nice -n 15 "$PY" -m il.evaluate --run "$run" --episodes "$EVAL_EPISODES"
    done
    stamp "export of $BEST to static/models/teammate-grid-top-left.*"
    "$PY" -W ignore::DeprecationWarning -m il.export --run "$BEST" --name teammate-grid-top-left --out "$ROOT/static/models" \
        --results il/results/il-results.json
fi
# Every run's metrics (and longer evaluation) into the committed results.
mkdir -p il/results/runs
for d in il/runs/*/; do
    r=$(basename "$d")
    if [ -f "$d/metrics.json" ]; then cp "$d/metrics.json" "il/results/runs/$r.json"; fi
    if [ -f "$d/eval.json" ]; then cp "$d/eval.json" "il/results/runs/$r.eval.json"; fi
done
lap export

TOTAL=$(( $(date +%s) - START ))
{
    echo "{"
    for k in python build data bc rl plots export; do echo "  \"${k}_done_at_s\": ${T[$k]},"; done
    echo "  \"total_s\": $TOTAL, \"episodes\": $EPISODES, \"bc_updates\": $BC, \"bc_long_updates\": \"$BC_LONG\", \"rl_steps\": $RL, \"ft_steps\": $FT,"
    echo "  \"finished\": \"$(date -u +%Y-%m-%dT%H:%M:%SZ)\", \"nproc\": $(nproc)"
    echo "}"
} > il/results/reproduce.json
stamp "done in $TOTAL s (train/il/results/reproduce.json)"
