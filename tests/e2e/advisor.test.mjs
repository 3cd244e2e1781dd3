// End-to-end tests of the advisor in solo mode (`&advisor=on|off|rules`):
// interventions given to the participant appear in #advisor-log with the
// mission time, what the advisor held back never does, and the downloaded
// session log holds both (`Intervention:Chat`, `Intervention:Withheld`).
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { spawnSync } from 'node:child_process';
import { readFileSync } from 'node:fs';
import { join } from 'node:path';
import { tmpdir } from 'node:os';
import { ctx, artifacts, attr, step, openPage, phaseIs } from './harness.mjs';

// A participant who stands still as the transporter on saturn-b, seed 2: the
// AI medic soon waits alone at a critical victim, and the critical-waiting
// rule (the first rule; others only add to it) asks the transporter to come
// at step 1334 of 4080 (planning included). Chosen by running the trial
// natively with an idle transporter: the earliest intervention addressed to
// the participant among the missions and seeds tried.
const ADVISED = 'index.html?mode=solo&mission=saturn-b&role=transporter&seed=2&speed=1000';
const ME = 'transporter (you)';
const NOT_LOADED = 'the model is not loaded yet';
/** The step after which an intervention to the participant has surely come. */
const FIRST_TO_ME = 1334;

/** The advisor the page runs (`#advisor-panel[data-mode]`, set once the trial is made). */
async function advisorMode(page) {
  await page.waitForFunction(() => document.querySelector('#advisor-panel')?.dataset.mode, null, { timeout: 30000 });
  return attr(page, '#advisor-panel', 'data-mode');
}

/** The intervention lines of #advisor-log. */
const shownInterventions = (page) => page.$$eval('#advisor-log li.intervention', (lis) =>
  lis.map((li) => ({ text: li.textContent, type: li.dataset.type, time: li.dataset.time })));

/** Plays the mission out, downloads the session log and returns its lines (parsed). */
async function playOutAndDownload(page, name) {
  await phaseIs(page, 'ended', 400000);
  await page.locator('#end').waitFor({ state: 'visible' });
  const [download] = await Promise.all([
    page.waitForEvent('download'),
    page.locator('#download-log').click(),
  ]);
  const file = join(tmpdir(), `usar-e2e-${name}-${process.pid}.jsonl`);
  await download.saveAs(file);
  const r = spawnSync(ctx.bin, ['replay', file], { encoding: 'utf8' });
  assert.equal(r.status, 0, `usar replay failed: ${r.stderr}`);
  const summary = JSON.parse(r.stdout.trim().split('\n').pop());
  assert.equal(summary.ok, true, 'an advised session replays exactly');
  return readFileSync(file, 'utf8').trim().split('\n').map((l) => JSON.parse(l));
}

const subType = (lines, t) => lines.filter((l) => l.msg.sub_type === t);

test('solo &advisor=rules: interventions in the advisor panel with the time, and in the log', async () => {
  const errors = [];
  const page = await openPage(ADVISED + '&advisor=rules', errors);
  assert.equal(await advisorMode(page), 'rules');
  await page.locator('#advisor-log li.intervention').first().waitFor({ timeout: 300000 });
  await page.screenshot({ path: join(artifacts, 'advisor-solo.png') });
  const lines = await playOutAndDownload(page, 'advisor-rules');
  const shown = await shownInterventions(page);
  console.log('shown', shown.length, JSON.stringify(shown[0]));
  assert.ok(shown.length >= 1);
  const given = subType(lines, 'Intervention:Chat');
  assert.ok(given.length >= 1, 'the log has Intervention:Chat lines');
  for (const g of given) {
    assert.ok(g.data.type && g.data.type !== 'chat', `a rule's kind as type: ${JSON.stringify(g.data)}`);
    assert.equal(g.data.withheld, undefined);
  }
  const mine = given.filter((g) => g.data.receivers.includes(ME));
  // Each line shown is one given to the participant, with its time and kind;
  // all of them, unless the panel (which keeps its last 30 lines, teammates'
  // requests included) is full.
  const panel = await page.locator('#advisor-log li').count();
  if (panel < 30) assert.equal(shown.length, mine.length);
  else assert.ok(shown.length <= mine.length);
  for (const s of shown) {
    assert.match(s.text, /^\[\d+ : \d\d\] /);
    const g = mine.find((m) => s.text === `[${m.data.mission_timer}] ${m.data.content}`);
    assert.ok(g, `shown but not given to the participant: ${s.text}`);
    assert.equal(s.type, g.data.type);
    assert.equal(s.time, g.data.mission_timer);
  }
  // Nothing held back was shown.
  for (const w of subType(lines, 'Intervention:Withheld')) {
    assert.ok(!shown.some((s) => s.text.endsWith(w.data.content) && s.time === w.data.mission_timer));
  }
  assert.deepEqual(errors, []);
  await page.close();
});

test('solo &advisor=on: the shipped gate loads after the first frame and decides', async () => {
  const errors = [];
  // Slower than the other advisor tests, so the mission is still on when the
  // model has loaded (at speed 1000 it is over in about a second).
  const page = await openPage(ADVISED.replace('speed=1000', 'speed=100') + '&advisor=on', errors);
  assert.equal(await advisorMode(page), 'on');
  const lines = await playOutAndDownload(page, 'advisor-on');
  const gate = await attr(page, '#advisor-panel', 'data-gate');
  console.log('gate', gate, await attr(page, '#advisor-panel', 'data-gate-error'));
  assert.equal(gate, 'ready');
  const held = subType(lines, 'Intervention:Withheld');
  const reasons = held.map((w) => w.data.withheld);
  console.log('held back', held.length, 'delivered', subType(lines, 'Intervention:Chat').length);
  // Before the model has loaded (the mission runs at speed 1000) candidates
  // wait with that reason; then the gate judges each one, within the limits.
  for (const why of reasons) {
    assert.ok(why === NOT_LOADED || why === 'no features yet' || /^rate limit: /.test(why) || /^the model expects [+-]\d+\.\d M1 from it$/.test(why), why);
  }
  assert.ok(reasons.some((why) => why.startsWith('the model expects')), 'the gate judged candidates');
  // What the gate delivered to the participant is shown; nothing it held back is.
  const shown = await shownInterventions(page);
  const mine = subType(lines, 'Intervention:Chat').filter((g) => g.data.receivers.includes(ME));
  if ((await page.locator('#advisor-log li').count()) < 30) assert.equal(shown.length, mine.length);
  for (const w of held) {
    assert.ok(!shown.some((s) => s.text.endsWith(w.data.content) && s.time === w.data.mission_timer));
  }
  assert.deepEqual(errors, []);
  await page.close();
});

test('solo &advisor=off: no advisor, no interventions', async () => {
  const errors = [];
  const page = await openPage(ADVISED + '&advisor=off', errors);
  assert.equal(await advisorMode(page), 'off');
  await page.waitForFunction((s) => Number(document.querySelector('#status')?.dataset.step) > s,
    FIRST_TO_ME + 400, { timeout: 300000 });
  assert.ok((await step(page)) > FIRST_TO_ME);
  assert.deepEqual(await shownInterventions(page), []);
  assert.deepEqual(errors, []);
  await page.close();
});

test('a bad &advisor= value is an error on the page, and nothing starts', async () => {
  const errors = [];
  const page = await openPage('index.html?mode=solo&mission=saturn-b&seed=2&advisor=maybe', errors);
  await page.waitForFunction(() => document.querySelector('#status')?.dataset.error, null, { timeout: 30000 });
  const error = await attr(page, '#status', 'data-error');
  assert.match(error, /advisor must be on, off or rules, not "maybe"/);
  assert.match(await page.locator('#status').textContent(), /^error: advisor must be/);
  await page.waitForTimeout(500);
  assert.equal(await attr(page, '#status', 'data-step'), '0', 'no trial ran');
  assert.equal(await attr(page, '#status', 'data-phase'), 'loading');
  assert.ok(errors.some((e) => /advisor must be/.test(e)), 'the error is on the console too');
  await page.close();
});
