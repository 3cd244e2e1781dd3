#!/usr/bin/env bash
# Builds the browser client into static/pkg (served with index.html at the repository root),
# and the forecasting runtime (forecast/, tract) into static/forecast: a second wasm module the
# page loads after its first frame, so it is not part of the first load.
# Profile wasm-release (root Cargo.toml): opt-level "s", fat LTO, panic=abort, stripped.
# Needs: rustup target wasm32-unknown-unknown, wasm-pack, wasm-bindgen 0.2.130 on PATH.
set -euo pipefail
cd "$(dirname "$0")/.."
# The API's TypeScript declarations (usar_web.d.ts, with web/src/api.d.ts) ship with the package.
wasm-pack build web --profile wasm-release --target web --out-dir ../static/pkg
rm -f static/pkg/.gitignore static/pkg/package.json static/pkg/README.md
# tract's wasm kernels need SIMD (every current browser has it): without it one forecast
# takes about 12 ms in headless Chromium, with it about 4 (README, "Performance").
# scripts/test.sh runs the golden tests with the same flag.
RUSTFLAGS="${RUSTFLAGS:-} -C target-feature=+simd128" \
  wasm-pack build forecast --profile wasm-release --target web --out-dir ../static/forecast --no-typescript
rm -f static/forecast/.gitignore static/forecast/package.json static/forecast/README.md
ls -l static/pkg static/forecast
