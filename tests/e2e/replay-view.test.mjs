// End-to-end test of the watch view fed by a session log (`mode=watch&log=URL`):
// `usar replay --serve LOG` serves the page and a log written by `usar generate`; the
// page fetches it, re-simulates it to the end (the final score is what `usar replay`
// says), and its seek slider goes back and forth.
// Run: cd tests && node --test e2e/
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { join } from 'node:path';
import { mkdtempSync, writeFileSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { spawn, spawnSync } from 'node:child_process';
import { ctx, root, artifacts, attr, step } from './harness.mjs';

test('replay view: usar replay --serve plays a log to the replayed score, and seeks back and forth', async (t) => {
  // A short all-AI mission, logged by the generator.
  const dir = mkdtempSync(join(tmpdir(), 'usar-replay-view-'));
  const cfg = join(dir, 'config.json');
  writeFileSync(cfg, JSON.stringify({ mission_steps: 1200, planning: false }));
  const gen = spawnSync(ctx.bin, ['generate', '--config', cfg, '--out', dir, '--seed', '3'], { encoding: 'utf8' });
  assert.equal(gen.status, 0, `usar generate failed: ${gen.stderr}`);
  const log = join(dir, 'episode-00000.jsonl');
  const r = spawnSync(ctx.bin, ['replay', log], { encoding: 'utf8' });
  assert.equal(r.status, 0, `usar replay failed: ${r.stderr}`);
  const summary = JSON.parse(r.stdout.trim().split('\n').pop());
  // `usar replay --serve` checks the log, then serves the page and the log and prints
  // the watch view's URL.
  const server = spawn(ctx.bin, ['replay', log, '--serve', '--addr', '127.0.0.1:0', '--dir', root],
    { stdio: ['ignore', 'pipe', 'inherit'] });
  t.after(() => { server.kill(); rmSync(dir, { recursive: true, force: true }); });
  const url = await new Promise((resolve, reject) => {
    let out = '';
    server.stdout.on('data', (d) => {
      out += d;
      const m = out.match(/http:\/\/127\.0\.0\.1:\d+\/index\.html\?mode=watch&log=\S+/);
      if (m) resolve(m[0]);
    });
    server.on('exit', (c) => reject(new Error(`usar replay --serve exited with ${c}: ${out}`)));
    setTimeout(() => reject(new Error(`usar replay --serve printed no URL: ${out}`)), 20000);
  });
  console.log('usar replay --serve:', url);

  const errors = [];
  const page = await ctx.browser.newPage();
  page.on('pageerror', (e) => errors.push(String(e)));
  page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
  await page.goto(`${url}&speed=400`);
  await page.locator('#end').waitFor({ state: 'visible', timeout: 120000 });
  assert.equal(await attr(page, '#watch-source', 'data-source'), 'log');
  assert.equal((await page.locator('#final-score').textContent()).trim(), String(summary.score));
  assert.equal(await step(page), summary.steps);
  assert.equal(Number(await attr(page, '#seek', 'max')), summary.steps);
  console.log('replayed in the page to', summary.steps, 'steps, score', summary.score);

  // Seek back to step 100 (a fresh replayer from the start), paused.
  await page.locator('#pause').click();
  await page.locator('#seek').fill('100');
  await page.waitForFunction(() => document.querySelector('#status')?.dataset.step === '100', null, { timeout: 20000 });
  assert.equal(await page.locator('#end').isHidden(), true, 'the end screen stays after seeking back');
  assert.equal(await page.locator('#event-ticker li').count(), 0, 'the ticker of the future is cleared');
  await page.locator('#follow').selectOption('1');
  await page.waitForTimeout(500);
  await page.screenshot({ path: join(artifacts, 'replay-view.png') });
  // Forward again to the end: the same score.
  await page.locator('#seek').fill(String(summary.steps));
  await page.locator('#end').waitFor({ state: 'visible', timeout: 20000 });
  assert.equal((await page.locator('#score').textContent()).trim(), String(summary.score));
  assert.deepEqual(errors, []);
  await page.close();
});
