// End-to-end test of solo mode with learned teammates (`&teammates=learned`):
// the page reads the model card, draws its first frame from the card's
// environment, loads the policy (tract in the second wasm module, as
// WasmPolicy) and only then starts the mission; the two AI seats are the
// model's (`learned-…` in the log) and act; the session log replays
// natively without the model. Needs static/forecast built (scripts/build-web.sh).
// The hosted test plays the same teammate on the server (`usar serve` loads
// it by default) from `/play?…&teammates=learned`.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { spawnSync } from 'node:child_process';
import { existsSync, readFileSync, writeFileSync } from 'node:fs';
import { join } from 'node:path';
import { tmpdir } from 'node:os';
import { ctx, artifacts, attr, openPage, openIn, launchBrowser, phaseIs } from './harness.mjs';

const LEARNED = 'index.html?mode=solo&teammates=learned&seed=4&speed=20';

/** The learned solo page, with the model's ONNX request answered by `handler`. */
async function pageHolding(handler, errors = []) {
  const page = await ctx.browser.newPage();
  page.on('pageerror', (e) => errors.push(String(e)));
  page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
  await page.route('**/models/teammate-grid-top-left.onnx', handler);
  await page.goto(ctx.base + LEARNED);
  return page;
}

const waitingState = (page) => page.evaluate(() => ({
  learned: document.querySelector('#ai-note').dataset.learned,
  phase: document.querySelector('#status').dataset.phase,
  status: document.querySelector('#status').textContent,
  step: Number(document.querySelector('#status').dataset.step),
}));

test('solo &teammates=learned: the model loads after the first frame, then its seats play', async () => {
  const errors = [];
  const t0 = Date.now();
  // The model's bytes are held back until the test has seen the page wait.
  let release;
  const held = new Promise((r) => { release = r; });
  const page = await pageHolding(async (route) => { await held; await route.continue(); }, errors);
  // The first frame is drawn while the model loads, and the mission waits.
  await page.waitForFunction(() => document.querySelector('#perf')?.dataset.firstFrameMs, null, { timeout: 60000 });
  assert.equal(await attr(page, '#ai-note', 'data-ai'), 'learned');
  assert.match(await page.locator('#ai-note').textContent(), /learned/);
  await page.waitForTimeout(1500);
  const early = await waitingState(page);
  console.log('after the first frame', JSON.stringify(early));
  assert.equal(early.learned, 'loading');
  assert.equal(early.phase, 'loading');
  assert.equal(early.status, 'Loading the learned teammates…');
  assert.equal(early.step, 0, 'the mission does not start before the model is there');
  release();
  await page.waitForFunction(() => ['ready', 'failed'].includes(document.querySelector('#ai-note')?.dataset.learned),
    null, { timeout: 120000 });
  assert.equal(await attr(page, '#ai-note', 'data-learned'), 'ready', await attr(page, '#ai-note', 'data-learned-error'));
  console.log(`model ready after ${Date.now() - t0} ms`);
  // No planning stage: the mission starts at once.
  await phaseIs(page, 'mission', 60000);
  await page.waitForFunction(() => Number(document.querySelector('#status')?.dataset.step) >= 100, null, { timeout: 120000 });
  await page.screenshot({ path: join(artifacts, 'learned-solo.png') });
  await phaseIs(page, 'ended', 300000);
  await page.locator('#end').waitFor({ state: 'visible' });

  const text = await page.evaluate(() => globalThis.usarMission.log());
  const lines = text.trim().split('\n').map((l) => JSON.parse(l));
  const start = lines.find((l) => l.msg.sub_type === 'start');
  const { config, players } = start.data;
  console.log('config', JSON.stringify(config));
  assert.equal(config.planning, false, 'the card\'s environment: no planning stage');
  assert.notEqual(start.data.region, 'full', 'the card\'s region, not the whole building');
  assert.equal(players[0].kind, 'human');
  for (const i of [1, 2]) {
    assert.equal(players[i].kind, 'ai');
    assert.equal(players[i].participant_id, `learned-${players[i].role}-${i}`);
  }
  // Both learned seats acted: actions other than standing still, and moves.
  const states = lines.filter((l) => l.msg.sub_type === 'state');
  assert.ok(states.length > 100, `${states.length} state lines`);
  for (const i of [1, 2]) {
    const acted = states.filter((s) => s.data.inputs[i] && s.data.inputs[i].action !== 'still').length;
    const first = start.data.initial_players[i];
    const moved = states.some((s) => s.data.players[i].x !== first.x || s.data.players[i].z !== first.z);
    console.log(`seat ${i}: ${acted} actions that are not still, moved ${moved}`);
    assert.ok(acted >= 20, `the learned seat ${i} acted`);
    assert.ok(moved, `the learned seat ${i} moved`);
  }
  // The log replays natively, bit for bit, without the model.
  const file = join(tmpdir(), `usar-e2e-learned-${process.pid}.jsonl`);
  writeFileSync(file, text);
  const r = spawnSync(ctx.bin, ['replay', file], { encoding: 'utf8' });
  assert.equal(r.status, 0, `usar replay failed: ${r.stderr}`);
  assert.equal(JSON.parse(r.stdout.trim().split('\n').pop()).ok, true, 'the learned session replays');
  assert.deepEqual(errors, []);
  await page.close();
});

test('solo &teammates=learned: a model that cannot load is an error, and nothing starts', async () => {
  const page = await pageHolding((route) => route.fulfill({ status: 404, body: 'gone' }));
  await page.waitForFunction(() => document.querySelector('#ai-note')?.dataset.learned === 'failed', null, { timeout: 60000 });
  const e = await attr(page, '#status', 'data-error');
  assert.match(e, /^the learned teammates could not be loaded: .*HTTP 404/);
  await page.waitForTimeout(1000);
  const s = await waitingState(page);
  assert.equal(s.step, 0, 'no planning agents took over');
  assert.equal(await attr(page, '#ai-note', 'data-ai'), 'learned');
  await page.close();
});

test('solo &teammates=learned with a mission is refused, naming the field', async () => {
  const page = await openPage('index.html?mode=solo&teammates=learned&mission=saturn-b&seed=1');
  await page.waitForFunction(() => document.querySelector('#status')?.dataset.error, null, { timeout: 30000 });
  const e = await attr(page, '#status', 'data-error');
  assert.match(e, /^mission cannot be set with teammates=learned: the learned teammates play the environment they were trained in/);
  await page.close();
});

test('hosted &teammates=learned: the server\'s model plays the two free seats in its region, and the log replays', async (t) => {
  const browser = await launchBrowser();
  t.after(() => browser.close());
  const errors = [];
  const team = `LRN-${process.pid}`;
  const page = await openIn(await browser.newContext({ viewport: { width: 640, height: 400 } }),
    `play?team=${team}&teammates=learned&speed=8&role=medic&name=Lu`, errors);
  await page.locator('#lobby-seats li[data-me=true]').waitFor({ timeout: 30000 });
  await page.locator('#lobby-start').click();
  await phaseIs(page, 'mission', 30000);
  // Seated: the server told the page its region, and the page draws it.
  await page.waitForFunction(() => document.querySelector('#conn')?.dataset.seat !== undefined, null, { timeout: 30000 });
  const list = await (await fetch(ctx.base + 'api/sessions')).json();
  const live = list.find((x) => x.team === team);
  assert.ok(live, `no live session of team ${team}`);
  await page.waitForFunction(() => Number(document.querySelector('#status')?.dataset.step) >= 40, null, { timeout: 60000 });
  await page.screenshot({ path: join(artifacts, 'learned-hosted.png') });
  await page.locator('#end').waitFor({ state: 'visible', timeout: 120000 });
  const shown = (await page.locator('#final-score').textContent()).trim();
  // The server's log: the card's environment, the model's seats, and a replay
  // to the score the page showed.
  const file = join(ctx.data, 'sessions', `${live.session}.jsonl`);
  for (let i = 0; i < 50 && !existsSync(file); i++) await new Promise((r) => setTimeout(r, 200));
  const lines = readFileSync(file, 'utf8').trim().split('\n').map((l) => JSON.parse(l));
  const start = lines.find((l) => l.msg.sub_type === 'start');
  assert.equal(start.data.config.region, 'top-left');
  assert.equal(start.data.config.planning, false);
  const ids = start.data.players.map((p) => p.participant_id);
  console.log('players', ids.join(', '), 'score', shown);
  assert.deepEqual(ids.slice(1), ['learned-engineer-1', 'learned-transporter-2']);
  const acted = lines.filter((l) => l.msg.sub_type === 'state')
    .filter((s) => [1, 2].some((i) => s.data.inputs[i] && s.data.inputs[i].action !== 'still')).length;
  assert.ok(acted >= 20, `${acted} steps where a learned seat acted`);
  const r = spawnSync(ctx.bin, ['replay', file], { encoding: 'utf8' });
  assert.equal(r.status, 0, `usar replay failed: ${r.stderr}`);
  const summary = JSON.parse(r.stdout.trim().split('\n').pop());
  assert.equal(summary.ok, true);
  assert.equal(String(summary.score), shown);
  assert.deepEqual(errors, []);
});
