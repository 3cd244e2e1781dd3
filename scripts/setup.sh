#!/usr/bin/env bash
# Installs what building and testing need, skipping whatever is already there:
#   scripts/setup.sh            wasm target, wasm-bindgen-cli (pinned), wasm-pack
#   scripts/setup.sh --browser  also what the tests need: Debian's chromium + chromedriver,
#                               the e2e and embedding examples' npm packages, the Python venv
# Used by scripts/play.sh and .ci/run; safe to run again (fast when all is present).
set -euo pipefail
cd "$(dirname "$0")/.."

export HOME="${HOME:-/root}"
export PATH="${CARGO_HOME:-$HOME/.cargo}/bin:$HOME/.cargo/bin:$PATH"
export DEBIAN_FRONTEND=noninteractive

# Must equal the wasm-bindgen version pinned in Cargo.toml / Cargo.lock.
WASM_BINDGEN_VERSION=0.2.130
WASM_TARGET=wasm32-unknown-unknown
browser=false
[ "${1:-}" = "--browser" ] && browser=true

log() { echo "setup: $*"; }
t0=$SECONDS
since() { echo "$((SECONDS - $1))s"; }

# Debian's PostgreSQL server programs (the newest major version installed).
pg_bin() { ls -d /usr/lib/postgresql/*/bin 2>/dev/null | sort -V | tail -1; }
command -v cargo >/dev/null && command -v rustup >/dev/null || {
  log "cargo/rustup not found on PATH ($PATH): install Rust with rustup first"; exit 1; }

if rustup target list --installed | grep -qx "$WASM_TARGET"; then
  log "target $WASM_TARGET present"
else
  log "installing target $WASM_TARGET"
  rustup target add "$WASM_TARGET"
fi

for comp in rustfmt clippy; do
  if rustup component list --installed | grep -q "^$comp"; then
    log "$comp present"
  else
    log "installing $comp"
    rustup component add "$comp"
  fi
done

# wasm-pack uses a wasm-bindgen on PATH only if its version matches Cargo.lock.
if wasm-bindgen --version 2>/dev/null | grep -qw "$WASM_BINDGEN_VERSION"; then
  log "wasm-bindgen $WASM_BINDGEN_VERSION present"
else
  log "installing wasm-bindgen-cli $WASM_BINDGEN_VERSION (a few minutes, once)"
  s=$SECONDS
  # --locked fails when the registry lacks a version named in the CLI's own
  # lockfile; a fresh resolution works then.
  nice -n 10 cargo install wasm-bindgen-cli --version "$WASM_BINDGEN_VERSION" --locked \
    || { log "locked install failed, retrying without --locked";
         nice -n 10 cargo install wasm-bindgen-cli --version "$WASM_BINDGEN_VERSION"; }
  log "wasm-bindgen-cli installed in $(since $s)"
fi

if v=$(wasm-pack --version 2>/dev/null); then
  log "$v present"
else
  log "installing wasm-pack (a few minutes, once)"
  s=$SECONDS
  nice -n 10 cargo install wasm-pack --locked \
    || { log "locked install failed, retrying without --locked";
         nice -n 10 cargo install wasm-pack; }
  log "wasm-pack installed in $(since $s)"
fi

if $browser; then
  if [ -x /usr/bin/chromium ] && [ -x /usr/bin/chromedriver ]; then
    log "chromium and chromedriver present"
  else
    log "installing chromium chromium-driver"
    s=$SECONDS
    apt-get update -qq
    apt-get install -y -qq chromium chromium-driver >/dev/null
    log "chromium installed in $(since $s)"
  fi
  if [ -f tests/package.json ]; then
    if [ -d tests/node_modules/playwright-core ]; then
      log "tests/node_modules present"
    elif [ -f tests/package-lock.json ]; then
      log "npm ci in tests/"
      (cd tests && npm ci --no-audit --no-fund)
    else
      log "npm install in tests/"
      (cd tests && npm install --no-audit --no-fund)
    fi
  fi
  # The study tests run against Postgres as well as SQLite: Debian's
  # PostgreSQL, whose cluster scripts/test.sh starts on loopback for them.
  if [ -x "$(pg_bin)/initdb" ] && [ -x "$(pg_bin)/pg_ctl" ]; then
    log "PostgreSQL present ($(pg_bin))"
  else
    log "installing postgresql"
    s=$SECONDS
    apt-get update -qq
    apt-get install -y -qq postgresql >/dev/null
    log "postgresql installed in $(since $s)"
  fi
  # jsPsych for the embedding examples (static/embed), pinned by its lockfile.
  if [ -d static/embed/node_modules/jspsych ]; then
    log "static/embed/node_modules present"
  else
    log "npm ci in static/embed/"
    (cd static/embed && npm ci --no-audit --no-fund)
  fi
fi

# The Python package's venv (python/), for the tests only (--browser is the
# test set-up; playing needs none of it): maturin and the test requirements,
# pinned in python/requirements-test.txt. Skipped when the venv already has
# exactly those versions.
PY_VENV="${USAR_PY_VENV:-$HOME/.cache/usar/venv-py}"
PY_REQS=python/requirements-test.txt
if $browser && [ -f "$PY_REQS" ] && command -v python3 >/dev/null; then
  s=$SECONDS
  if [ ! -x "$PY_VENV/bin/python" ]; then
    log "creating the Python venv $PY_VENV"
    python3 -m venv "$PY_VENV"
  fi
  want=$(grep -Ev '^\s*(#|$)' "$PY_REQS" | tr 'A-Z_' 'a-z-' | sort)
  have=$("$PY_VENV/bin/python" -m pip freeze 2>/dev/null | tr 'A-Z_' 'a-z-' | sort)
  if [ -z "$(comm -23 <(echo "$want") <(echo "$have"))" ]; then
    log "Python test requirements present in $PY_VENV"
  else
    log "installing the Python test requirements into $PY_VENV"
    "$PY_VENV/bin/python" -m pip install -q -r "$PY_REQS"
    log "Python requirements installed in $(since $s)"
  fi
fi

log "done in $(since $t0)"
