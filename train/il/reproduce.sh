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
# fixed-soft:6000"), BC_2K (CONFIG:UPDATES of behaviour cloning from
# scratch on EPISODES_2K expert episodes, the thesis's 2000, kind bc-2k;
# default "fixed-hard:6000 victims:6000 all:6000"; then continued by
# BC_2K_LONG, default "all:12000", kind bc-2k-long), RL (joint env steps
# of online RL, default 10000), FT (of the BC policy's fine-tuning by
# online RL, default 2500), FT_LONG (CONFIG:STEPS of online RL fine-tuning
# the continued BC policy at Adam 1e-5, kind ft-long; default
# "fixed-soft:500000"; then the same at Adam 1e-6, kind ft-long-slow), RL_LONG (CONFIG:STEPS of online RL from scratch,
# kind rl-long; default "fixed-soft:500000"),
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
EPISODES_2K=${EPISODES_2K:-2000}
BC_2K=${BC_2K:-fixed-hard:6000 victims:6000 all:6000}
BC_2K_LONG=${BC_2K_LONG:-all:12000}
FT_LONG=${FT_LONG:-fixed-soft:500000}
RL_LONG=${RL_LONG:-fixed-soft:500000}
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
export PY USAR DATA EPISODES BC BC_LONG BC_LONG_EVAL BC_LR_END RL FT EPISODES_2K BC_2K BC_2K_LONG FT_LONG RL_LONG
# The budget a "CONFIG:N CONFIG:N" list gives configuration $2 (empty: none).
budget() { for e in $1; do if [ "${e%%:*}" = "$2" ]; then echo "${e#*:}"; fi; done; }
export -f budget
lane() {
    c=$1
    log=il/runs/$c.log
    {
        echo "[$c] expert data: $EPISODES episodes (usar generate)"
        nice -n 15 "$PY" -m il.data --usar "$USAR" --config "$c" --episodes "$EPISODES" --out "$DATA"
        echo "[$c] behaviour cloning: $BC updates"
        nice -n 15 "$PY" -m il.bc --data "$DATA" --config "$c" --updates "$BC" --eval-every $((BC / 2)) --out il/runs/bc-$c
        n=$(budget "$BC_LONG" "$c")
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
        n=$(budget "$BC_2K" "$c")
        if [ -n "$n" ]; then
            echo "[$c] expert data: $EPISODES_2K episodes; behaviour cloning on them from scratch: $n updates"
            nice -n 15 "$PY" -m il.data --usar "$USAR" --config "$c" --episodes "$EPISODES_2K" --out "$DATA-$EPISODES_2K"
            nice -n 15 "$PY" -m il.bc --data "$DATA-$EPISODES_2K" --config "$c" --updates "$n" --eval-every "$BC_LONG_EVAL" \
                --lr-end "$BC_LR_END" --kind bc-2k --out il/runs/bc-2k-$c
            n=$(budget "$BC_2K_LONG" "$c")
            if [ -n "$n" ]; then
                echo "[$c] behaviour cloning on them continued: $n updates"
                nice -n 15 "$PY" -m il.bc --data "$DATA-$EPISODES_2K" --config "$c" --updates "$n" --eval-every 1000 \
                    --lr-end "$BC_LR_END" --init il/runs/bc-2k-$c/model.pt --kind bc-2k-long --out il/runs/bc-2k-long-$c
            fi
        fi
        n=$(budget "$FT_LONG" "$c")
        if [ -n "$n" ] && [ -f il/runs/bc-long-$c/model.pt ]; then
            echo "[$c] the continued BC policy fine-tuned by online RL: $n joint steps"
            nice -n 15 "$PY" -m il.rl --config "$c" --steps "$n" --eval-every $((n / 10)) --lr 1e-5 --critic-warmup 25 \
                --init il/runs/bc-long-$c/model.pt --kind ft-long --out il/runs/ft-long-$c
            nice -n 15 "$PY" -m il.rl --config "$c" --steps "$n" --eval-every $((n / 10)) --lr 1e-6 --critic-warmup 25 \
                --init il/runs/bc-long-$c/model.pt --kind ft-long-slow --out il/runs/ft-long-slow-$c
        fi
        n=$(budget "$RL_LONG" "$c")
        if [ -n "$n" ]; then
            echo "[$c] online RL from scratch, longer: $n joint steps"
            nice -n 15 "$PY" -m il.rl --config "$c" --steps "$n" --eval-every $((n / 10)) --kind rl-long --out il/runs/rl-long-$c
        fi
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
# Every run's metrics (and longer evaluation) and every dataset's manifest
# (seeds, the experts' means) into the committed results.
mkdir -p il/results/runs
for c in $CONFIGS; do
    if [ -f "$DATA/$c.json" ]; then cp "$DATA/$c.json" "il/results/data-$c.json"; fi
    if [ -f "$DATA-$EPISODES_2K/$c.json" ]; then cp "$DATA-$EPISODES_2K/$c.json" "il/results/data-2k-$c.json"; fi
done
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
    echo "  \"episodes_2k\": $EPISODES_2K, \"bc_2k\": \"$BC_2K\", \"bc_2k_long\": \"$BC_2K_LONG\", \"ft_long\": \"$FT_LONG\", \"rl_long\": \"$RL_LONG\","
    echo "  \"finished\": \"$(date -u +%Y-%m-%dT%H:%M:%SZ)\", \"nproc\": $(nproc)"
    echo "}"
} > il/results/reproduce.json
stamp "done in $TOTAL s (train/il/results/reproduce.json)"
