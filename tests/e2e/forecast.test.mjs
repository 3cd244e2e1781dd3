// End-to-end tests of the projected final score: the forecaster (tract in the
// second wasm module, static/forecast/, and static/models/forecast-long.onnx)
// loads after the page's first frame, runs once per 10 s window in solo and
// watch modes, and publishes its own latency on #perf.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { join } from 'node:path';
import { artifacts, attr, openPage } from './harness.mjs';

/** Waits for the HUD's projection, and returns what it shows. */
async function projection(page) {
  await page.waitForFunction(() => document.querySelector('#forecast')?.dataset.state === 'ready' ||
    document.querySelector('#forecast')?.dataset.state === 'failed', null, { timeout: 60000 });
  assert.equal(await attr(page, '#forecast', 'data-state'), 'ready', await attr(page, '#forecast', 'data-error'));
  await page.waitForFunction(() => Number(document.querySelector('#forecast')?.dataset.window) >= 2, null, { timeout: 60000 });
  const p = await page.evaluate(() => {
    const f = document.querySelector('#forecast');
    return {
      m1: Number(f.dataset.m1), low: Number(f.dataset.low), high: Number(f.dataset.high),
      window: Number(f.dataset.window), text: f.textContent, visible: !f.hidden,
      score: Number(document.querySelector('#score').textContent),
      ms: Number(document.querySelector('#perf').dataset.forecastMs),
    };
  });
  console.log('projection', JSON.stringify(p));
  assert.ok(p.visible, '#forecast is shown');
  assert.ok(p.low <= p.m1 && p.m1 <= p.high, 'the band holds the projection');
  assert.ok(p.low >= 0 && p.high <= 950, 'within the mission\'s range');
  assert.ok(p.high > p.low, 'the band has a width');
  assert.match(p.text, /Projected \d+ \(\d+–\d+\)/);
  assert.ok(Number.isFinite(p.ms) && p.ms > 0, 'data-forecast-ms is published');
  return p;
}

test('solo: a projected final score with its band, loaded after the first frame', async () => {
  const errors = [];
  const page = await openPage('index.html?mode=solo&mission=saturn-a&role=engineer&seed=3&speed=40', errors);
  const p = await projection(page);
  // The runtime module was fetched only after the first frame was drawn.
  const timing = await page.evaluate(() => {
    const wasm = performance.getEntriesByType('resource').find((e) => e.name.includes('usar_forecast_bg.wasm'));
    return { wasm: wasm?.startTime, firstFrame: Number(document.querySelector('#perf').dataset.firstFrameMs) };
  });
  console.log('forecast module requested at', timing.wasm, 'ms; first frame at', timing.firstFrame, 'ms');
  assert.ok(timing.wasm !== undefined, 'the forecast module was loaded');
  assert.ok(timing.wasm >= timing.firstFrame - 1, 'the forecaster was fetched before the first frame');
  // It keeps forecasting as windows pass.
  await page.waitForFunction((w) => Number(document.querySelector('#forecast')?.dataset.window) > w + 2, p.window, { timeout: 60000 });
  await page.screenshot({ path: join(artifacts, 'forecast-solo.png') });
  assert.deepEqual(errors, []);
  await page.close();
});

test('solo with &forecast=off: no projection and no model is fetched', async () => {
  const requested = [];
  // Without the learned advisor gate (`&advisor=on`, the default), which the same module runs.
  const page = await openPage('index.html?mode=solo&mission=saturn-a&seed=3&speed=40&forecast=off&advisor=rules');
  page.on('request', (r) => requested.push(r.url()));
  await page.waitForFunction(() => document.querySelector('#status')?.dataset.phase === 'mission', null, { timeout: 30000 });
  await page.waitForFunction(() => Number(document.querySelector('#status')?.dataset.step) > 480 + 200, null, { timeout: 30000 });
  assert.equal(await attr(page, '#forecast', 'data-state'), 'off');
  assert.equal(await page.locator('#forecast').isHidden(), true);
  const all = requested.concat(await page.evaluate(() => performance.getEntriesByType('resource').map((e) => e.name)));
  assert.ok(!all.some((u) => u.includes('forecast')), `fetched: ${all.filter((u) => u.includes('forecast'))}`);
  await page.close();
});

test('watch: the projection follows the watched team', async () => {
  const errors = [];
  const page = await openPage('index.html?mode=watch&mission=saturn-b&seed=2&speed=64', errors);
  const p = await projection(page);
  assert.ok(p.m1 >= p.score);
  await page.screenshot({ path: join(artifacts, 'forecast-watch.png') });
  assert.deepEqual(errors, []);
  await page.close();
});
