// End-to-end tests of watch mode (spectator of an AI team) and graph mode.
// Run: cd tests && node --test e2e/
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { join } from 'node:path';
import { tmpdir } from 'node:os';
import { spawnSync } from 'node:child_process';
import { ctx, artifacts, attr, step, openPage, phaseIs } from './harness.mjs';

test('watch mode: step advances, pause stops it, single step advances exactly one', async () => {
  const errors = [];
  // 32x leaves the mission about 28 s of wall time: enough for the steps below even when
  // the solo tests run beside this file and SwiftShader draws only a few frames a second.
  const page = await openPage('index.html?mode=watch&mission=saturn-a&seed=2&speed=32', errors);
  await phaseIs(page, 'mission', 60000);
  assert.equal(await page.locator('#backend').textContent(), 'webgl2');
  const s0 = await step(page);
  await page.waitForFunction((s) => Number(document.querySelector('#status')?.dataset.step) > s + 10, s0, { timeout: 20000 });
  await page.locator('#event-ticker li').first().waitFor({ timeout: 30000 });
  // Follow the first agent in first person, then pause.
  await page.locator('#follow').selectOption('0');
  await page.waitForTimeout(800);
  await page.screenshot({ path: join(artifacts, 'watch.png') });
  await page.locator('#pause').click();
  assert.equal(await attr(page, '#pause', 'data-paused'), 'true');
  const s1 = await step(page);
  await page.waitForTimeout(800);
  assert.equal(await step(page), s1, 'pause did not stop the clock');
  await page.locator('#step-once').click();
  await page.waitForFunction((s) => Number(document.querySelector('#status')?.dataset.step) === s + 1, s1, { timeout: 5000 });
  await page.waitForTimeout(500);
  assert.equal(await step(page), s1 + 1, 'single step advanced more than one');
  await page.keyboard.press('.');
  await page.waitForFunction((s) => Number(document.querySelector('#status')?.dataset.step) === s + 2, s1, { timeout: 5000 });
  await page.keyboard.press('p');
  await page.waitForFunction((s) => Number(document.querySelector('#status')?.dataset.step) > s + 5, s1, { timeout: 10000 });
  // Hide the first-person view: the map takes the whole canvas.
  await page.locator('#follow').selectOption('none');
  await page.locator('#speed').selectOption('1');
  await page.waitForTimeout(500);
  await page.screenshot({ path: join(artifacts, 'watch-map.png') });
  const ticker = await page.locator('#event-ticker li').allTextContents();
  console.log('event ticker:', JSON.stringify(ticker.slice(0, 5)));
  assert.deepEqual(errors, []);
  await page.close();
});

test('graph mode: the heuristic team moves on the room graph', async () => {
  const errors = [];
  const page = await openPage('index.html?mode=graph&region=right&seed=1&speed=6', errors);
  await phaseIs(page, 'mission', 60000);
  await page.waitForFunction(() => Number(document.querySelector('#status')?.dataset.step) >= 12, null, { timeout: 30000 });
  const actions = await page.locator('#graph-actions li').allTextContents();
  assert.ok(actions.length > 0, 'no actions listed');
  assert.ok(actions.some((a) => a.includes('→')), `no move listed: ${actions}`);
  console.log('graph actions:', JSON.stringify(actions.slice(0, 6)));
  await page.screenshot({ path: join(artifacts, 'graph.png') });
  assert.deepEqual(errors, []);
  await page.close();
});

test('watch mode: a whole AI mission, its session log replays natively to the same score', async () => {
  const errors = [];
  const page = await openPage('index.html?mode=watch&mission=saturn-b&seed=5&speed=1000', errors);
  await phaseIs(page, 'ended', 400000);
  const score = (await page.locator('#score').textContent()).trim();
  const [download] = await Promise.all([
    page.waitForEvent('download'),
    page.locator('#download-log').click(),
  ]);
  const file = join(tmpdir(), `usar-e2e-watch-${process.pid}.jsonl`);
  await download.saveAs(file);
  const r = spawnSync(ctx.bin, ['replay', file], { encoding: 'utf8' });
  assert.equal(r.status, 0, `usar replay failed: ${r.stderr}`);
  const summary = JSON.parse(r.stdout.trim().split('\n').pop());
  console.log('watch replay', JSON.stringify(summary), 'page score', score);
  assert.equal(String(summary.score), score);
  assert.ok(Number(score) > 0);
  assert.deepEqual(errors, []);
  await page.close();
});
