#!/usr/bin/env bash
# Runs every test of the project: the README's test command, and what .ci/run
# calls. Needs what scripts/setup.sh --browser installs.
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH="$HOME/.cargo/bin:$PATH"
target="${CARGO_TARGET_DIR:-target}"
# Each step says when it started (seconds into the run), for the CI budgets.
step() { echo; echo "== [${SECONDS} s] $*"; }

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
step "cargo test --workspace (the study tests on SQLite and on a throwaway PostgreSQL)"
# A cluster of its own on a free loopback port, gone when the tests end;
# USAR_TEST_POSTGRES names it (or an existing server, when already set).
if [ -z "${USAR_TEST_POSTGRES:-}" ]; then
  pg_bin=$(ls -d /usr/lib/postgresql/*/bin 2>/dev/null | sort -V | tail -1)
  if [ -n "$pg_bin" ]; then
    pgdir=$(mktemp -d /tmp/usar-pg.XXXXXX)
    # initdb refuses to run as root: the cluster belongs to Debian's postgres user.
    as_pg() { if [ "$(id -u)" = 0 ]; then runuser -u postgres -- "$@"; else "$@"; fi; }
    [ "$(id -u)" = 0 ] && chown postgres "$pgdir"
    as_pg "$pg_bin/initdb" -D "$pgdir/data" -U usar --auth=trust -E UTF8 >/dev/null
    pgport=$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
    as_pg "$pg_bin/pg_ctl" -D "$pgdir/data" -l "$pgdir/log" -w \
      -o "-c listen_addresses=127.0.0.1 -p $pgport -k $pgdir -c fsync=off" start >/dev/null
    trap 'as_pg "$pg_bin/pg_ctl" -D "$pgdir/data" -m immediate stop >/dev/null 2>&1; rm -rf "$pgdir"' EXIT
    export USAR_TEST_POSTGRES="postgres://usar@127.0.0.1:$pgport/postgres"
    echo "PostgreSQL on 127.0.0.1:$pgport"
  fi
fi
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
step "all tests passed"
