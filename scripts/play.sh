#!/usr/bin/env bash
# Sets everything up, builds the browser client and the server, and serves the
# game on 127.0.0.1. Open the printed URL to play. PORT=9000 picks another port.
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH="${CARGO_HOME:-$HOME/.cargo}/bin:$HOME/.cargo/bin:$PATH"
bash scripts/setup.sh
bash scripts/build-web.sh
cargo build --release --bin usar
exec "${CARGO_TARGET_DIR:-target}/release/usar" serve --port "${PORT:-8080}"
