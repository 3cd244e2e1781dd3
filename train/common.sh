# Sourced by the training pipelines' scripts (from the repository root):
# stage timing and the Python venv they share.

START=$(date +%s)
declare -A T
# `stamp NAME MESSAGE`: a progress line; `lap STAGE`: when STAGE ended.
stamp_as() { echo "[$1 $(( $(date +%s) - START )) s] $2"; }
lap() { T[$1]=$(( $(date +%s) - START )); }

# Creates $VENV from train/forecast/requirements.txt unless it already
# imports the modules named; sets PY to its python.
ensure_venv() {
    if ! "$VENV/bin/python" -c "import $1" 2>/dev/null; then
        echo "creating $VENV from train/forecast/requirements.txt"
        python3 -m venv "$VENV"
        "$VENV/bin/pip" install -q -r train/forecast/requirements.txt
    fi
    PY=$VENV/bin/python
}
