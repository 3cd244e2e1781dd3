#!/usr/bin/env bash
# Runs every test of the project: the README's test command, and what .ci/run calls.
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH="$HOME/.cargo/bin:$PATH"

echo "== cargo fmt --check"
cargo fmt --all -- --check
echo "== cargo clippy -- -D warnings"
cargo clippy --workspace --all-targets -- -D warnings
echo "== cargo test --workspace"
cargo test --workspace
echo "== wasm-pack test --headless --chrome crate"
wasm-pack test --headless --chrome crate
