#!/usr/bin/env bash
# Measures the browser client's budgets in Debian's headless Chromium and
# prints them as a table, or with --json as exactly one JSON line:
#   {"bundle_gz_bytes": N, "first_frame_ms": X, "frame_ms": {...}, "forecast": {...}}
# (what each figure is: the header of tests/bench-web.mjs). `usar bench web`
# runs this script.
#
#   scripts/bench-web.sh [--json] [--seconds S] [--windows N] [--forecasts N] [--no-build]
#
# --seconds S: measure each page mode for at least S seconds (default 5)
# --windows N: and at least N windows of 30 frames (default 3).
# --forecasts N: time N forecasts of the page's forecaster (default 20).
# --no-build:  use the page in static/pkg and the usar binary as they are.
# Otherwise it builds the release page (scripts/build-web.sh) and, unless
# USAR_BIN names a usar binary, `cargo build -p usar`; build output goes to
# stderr. Needs what scripts/setup.sh --browser installs.
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH="${CARGO_HOME:-$HOME/.cargo}/bin:$HOME/.cargo/bin:$PATH"
build=true
args=()
for a in "$@"; do
  case "$a" in
    --no-build) build=false ;;
    *) args+=("$a") ;;
  esac
done
target="${CARGO_TARGET_DIR:-target}"
if $build; then
  bash scripts/build-web.sh >&2
  [ -n "${USAR_BIN:-}" ] || cargo build -p usar >&2
fi
bin="${USAR_BIN:-$(cd "$target" 2>/dev/null && pwd)/debug/usar}"
[ -x "$bin" ] || { echo "bench-web: no usar binary at $bin (cargo build -p usar, or set USAR_BIN)" >&2; exit 1; }
for f in static/pkg/usar_web_bg.wasm static/forecast/usar_forecast_bg.wasm; do
  [ -f "$f" ] || { echo "bench-web: $f is not built (scripts/build-web.sh)" >&2; exit 1; }
done
[ -x /usr/bin/chromium ] && [ -d tests/node_modules/playwright-core ] || {
  echo "bench-web: needs /usr/bin/chromium and tests/node_modules (scripts/setup.sh --browser)" >&2; exit 1; }
exec node tests/bench-web.mjs --bin "$bin" "${args[@]}"
