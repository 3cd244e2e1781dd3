// Smoke test of `usar bench web --json` (scripts/bench-web.sh, tests/bench-web.mjs):
// on the page already built, with the shortest measurement, it prints exactly
// one JSON line with the budget keys. The figures themselves go in the README.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { spawn } from 'node:child_process';
import { ctx, root } from './harness.mjs';

function run(bin, args) {
  return new Promise((resolve, reject) => {
    const p = spawn(bin, args, { cwd: root, stdio: ['ignore', 'pipe', 'pipe'] });
    let stdout = '';
    let stderr = '';
    p.stdout.on('data', (d) => { stdout += d; });
    p.stderr.on('data', (d) => { stderr += d; });
    p.on('error', reject);
    p.on('exit', (status) => resolve({ status, stdout, stderr }));
  });
}

test('usar bench web --json prints one JSON line with the budgets', { timeout: 240000 }, async () => {
  const r = await run(ctx.bin, ['bench', 'web', '--json', '--no-build', '--seconds', '0.1', '--windows', '1', '--forecasts', '2']);
  assert.equal(r.status, 0, `usar bench web failed:\n${r.stderr}`);
  const lines = r.stdout.split('\n').filter((l) => l !== '');
  assert.equal(lines.length, 1, `expected one line on stdout, got:\n${r.stdout}`);
  const j = JSON.parse(lines[0]);
  console.log('bench web (smoke, 1 window per mode):', lines[0]);
  assert.deepEqual(Object.keys(j), ['bundle_gz_bytes', 'first_frame_ms', 'frame_ms', 'forecast']);
  assert.deepEqual(Object.keys(j.forecast), ['runtime_gz_bytes', 'models_gz_bytes', 'ms', 'total_gz_bytes']);
  assert.equal(j.forecast.total_gz_bytes, j.bundle_gz_bytes + j.forecast.runtime_gz_bytes);
  assert.ok(j.forecast.runtime_gz_bytes > 100_000 && j.forecast.models_gz_bytes > 100_000, JSON.stringify(j.forecast));
  assert.equal(j.forecast.ms.n, 2);
  assert.ok(j.forecast.ms.median > 0, `forecast ms ${j.forecast.ms.median}`);
  assert.deepEqual(Object.keys(j.frame_ms), ['solo', 'watch', 'graph']);
  assert.ok(Number.isInteger(j.bundle_gz_bytes) && j.bundle_gz_bytes > 100_000, `bundle_gz_bytes ${j.bundle_gz_bytes}`);
  for (const [k, v] of [['first_frame_ms', j.first_frame_ms], ...Object.entries(j.frame_ms)]) {
    assert.ok(typeof v === 'number' && Number.isFinite(v) && v > 0, `${k}: ${v}`);
  }
});
