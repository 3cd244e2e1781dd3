#!/usr/bin/env bash
# Runs every test of the project: the README's test command, and what .ci/run
# calls. Needs what scripts/setup.sh --browser installs.
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH="$HOME/.cargo/bin:$PATH"
target="${CARGO_TARGET_DIR:-target}"
step() { echo; echo "== $*"; }

step "cargo fmt --check"
cargo fmt --all -- --check
step "cargo clippy -- -D warnings (native, and the browser crate for wasm32)"
cargo clippy --workspace --all-targets -- -D warnings
cargo clippy -p usar-web --target wasm32-unknown-unknown -- -D warnings
cargo clippy -p usar-forecast --target wasm32-unknown-unknown -- -D warnings
# The Python package is a workspace of its own (python/Cargo.toml).
cargo fmt --manifest-path python/Cargo.toml -- --check
CARGO_TARGET_DIR="${USAR_PY_TARGET:-$HOME/.cache/usar/target-py}" \
  cargo clippy --manifest-path python/Cargo.toml -- -D warnings
step "cargo test --workspace"
cargo test --workspace
step "Python package: maturin develop --release, pytest python/tests"
# Built into the venv scripts/setup.sh made; the tests replay logs that the
# usar CLI of this tree writes, so it is built first (the e2e step below
# reuses the build).
cargo build -p usar
PY_VENV="${USAR_PY_VENV:-$HOME/.cache/usar/venv-py}"
(
  export VIRTUAL_ENV="$PY_VENV" PATH="$PY_VENV/bin:$PATH"
  export CARGO_TARGET_DIR="${USAR_PY_TARGET:-$HOME/.cache/usar/target-py}"
  export USAR_BIN
  USAR_BIN="$(realpath "$target")/debug/usar"
  (cd python && maturin develop --release --quiet)
  # Under CI (CI=true) a missing or stale CLI fails the log tests instead of
  # skipping them (python/tests/conftest.py); -rs lists every skip's reason.
  python -m pytest python/tests -q -p no:cacheprovider -rs
)
step "wasm-pack test --headless --chrome crate"
wasm-pack test --headless --chrome crate
step "wasm-pack test --headless --chrome web"
wasm-pack test --headless --chrome web
step "wasm-pack test --headless --chrome forecast (tract against the golden vectors)"
# With SIMD, as scripts/build-web.sh builds the module the page loads.
RUSTFLAGS="${RUSTFLAGS:-} -C target-feature=+simd128" wasm-pack test --headless --chrome forecast
step "browser end-to-end tests (Playwright, Debian's Chromium)"
bash scripts/build-web.sh
cargo build -p usar
(cd tests && USAR_BIN="$(cd .. && realpath "$target")/debug/usar" node --test e2e/)
