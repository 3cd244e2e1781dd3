// End-to-end tests of a study's participant side (static/study/, docs/studies.md)
// against the real server: `usar serve --study studies/test-tiny.toml` (started by
// the harness), each participant a browser context of their own, arriving by the
// study link as Prolific sends them.
//
// - Three participants go from the link to the completion code: screening,
//   consent, the browser check, instructions, the quiz (one fails once first),
//   the practice, the waiting room, the team mission, the survey. Reloads on the
//   way (and a lost token) land in the same phase.
// - A fourth, arriving while that team plays, waits in the lobby for the next team.
// - A participant who closes the tab mid-mission is replaced by an AI teammate
//   and, back within the grace period, resumes their seat (a copy of the tiny
//   study with a longer mission, so there is time to leave and come back).
// Run: cd tests && node --test e2e/study.test.mjs
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync, writeFileSync, existsSync, mkdtempSync } from 'node:fs';
import { join } from 'node:path';
import { tmpdir } from 'node:os';
import { ctx, root, artifacts, serverArgs, launchBrowser, openIn } from './harness.mjs';

const tiny = readFileSync(join(root, 'studies', 'test-tiny.toml'), 'utf8');
// The same study with a mission of 60 s instead of 7.5 s.
const longer = tiny
  .replace(/^name = .*$/m, 'name = "test-tiny-long"')
  .replace(/^mission_steps = \d+$/m, 'mission_steps = 480');
assert.notEqual(longer, tiny, 'studies/test-tiny.toml has no name or mission_steps line to change');
const longFile = join(mkdtempSync(join(tmpdir(), 'usar-e2e-study-')), 'test-tiny-long.toml');
writeFileSync(longFile, longer);
serverArgs.push('--study', join(root, 'studies', 'test-tiny.toml'), '--study', longFile);

const VIEW = { viewport: { width: 720, height: 480 } };
const t0 = Date.now();
const mark = (what) => console.log(`${((Date.now() - t0) / 1000).toFixed(1)} s: ${what}`);

const phaseOf = (page) => page.evaluate(() => document.body.dataset.phase);
/** Waits until the study page shows `phase` (one of several, if an array). */
async function phase(page, want, timeout = 30000) {
  const list = [want].flat();
  try {
    await page.waitForFunction((l) => l.includes(document.body.dataset.phase), list, { timeout });
  } catch (e) {
    const body = await page.evaluate(() => document.body.innerText.slice(0, 600)).catch(() => '?');
    throw new Error(`waiting for phase ${list.join('|')}: the page shows ${await phaseOf(page).catch(() => '?')}: ${body}\n${e.message}`);
  }
  return phaseOf(page);
}

/** A participant: their own browser context, on the study link with their Prolific ids. */
async function participant(browser, study, pid, errors) {
  const context = await browser.newContext(VIEW);
  const link = `study/${study}?PROLIFIC_PID=${pid}&STUDY_ID=e2e&SESSION_ID=s-${pid}`;
  const page = await openIn(context, link, errors);
  return { context, page, pid, link };
}

/** Screening to practice; resolves once in the lobby (or straight in the mission). */
async function toLobby(p, { wrongFirst = false, reloads = false } = {}) {
  const { page } = p;
  await phase(page, 'screening');
  assert.match(await page.locator('#progress-text').textContent(), /^Step 1 of \d+: /);
  await page.getByRole('radiogroup', { name: /18 or older/ }).getByLabel('yes').check();
  await page.getByRole('button', { name: 'Continue' }).click();
  await phase(page, 'consent');
  if (reloads) {
    await page.reload();
    await phase(page, 'consent');
  }
  await page.locator('#agree').click();
  await phase(page, 'check');
  await page.locator('#continue').waitFor({ timeout: 30000 });
  assert.equal(await page.locator('li[data-check=webgl2]').getAttribute('data-ok'), 'true', 'WebGL2 under SwiftShader');
  await page.locator('#continue').click();
  await phase(page, 'instructions');
  if (reloads) {
    // The token lost (another browser profile, storage cleared): the link's id arrives again.
    await page.evaluate(() => localStorage.clear());
    await page.reload();
    await phase(page, 'instructions');
  }
  await page.locator('#continue').click();
  await phase(page, 'quiz');
  const quiz = page.getByRole('radiogroup', { name: /treat victims/ });
  if (wrongFirst) {
    const left = Number(await page.locator('#attempts').getAttribute('data-left'));
    await quiz.getByLabel('The engineer').check();
    await page.getByRole('button', { name: 'Check my answers' }).click();
    await page.waitForFunction((n) => Number(document.querySelector('#attempts')?.dataset.left) === n - 1, left, { timeout: 10000 });
    assert.equal(await phaseOf(page), 'quiz');
  }
  await quiz.getByLabel('The medic').check();
  await page.getByRole('button', { name: 'Check my answers' }).click();
  await phase(page, 'practice');
  await page.locator('#start-practice').click();
  await page.locator('#game').waitFor({ timeout: 30000 });
  await page.locator('#practice-score').waitFor({ timeout: 120000 });
  await page.locator('#continue').click();
  return phase(page, ['lobby', 'mission']);
}

/**
 * The survey's answers, then the completion code. `dropFirst`: the network loses the
 * first two posts of the answers; the page says so, retries, and gets the code.
 */
async function survey(p, { dropFirst = false } = {}) {
  const { page } = p;
  await phase(page, 'survey', 120000);
  await page.getByRole('button', { name: 'Submit' }).click();
  await page.locator('#study .error').waitFor();
  await page.getByRole('radiogroup', { name: /demanding/ }).getByLabel('5').check();
  await page.getByRole('radiogroup', { name: /advisor/ }).getByLabel('no').check();
  await page.getByLabel(/Anything else/).fill('fine');
  let dropped = 0;
  if (dropFirst) {
    await page.route('**/api/study/*/step', (route) => (dropped++ < 2 ? route.abort('connectionreset') : route.continue()));
  }
  await page.getByRole('button', { name: 'Submit' }).click();
  if (dropFirst) {
    await page.locator('#net[data-state=retrying]').waitFor({ timeout: 10000 });
    assert.match(await page.locator('#net').textContent(), /Trying again in \d+ s/);
  }
  await phase(page, 'done', 30000);
  if (dropFirst) {
    assert.equal(dropped, 3, 'two posts lost, the third taken');
    await page.unroute('**/api/study/*/step');
  }
  return page.locator('#code').textContent();
}

/** The live session of team `team` (`--spectate`). */
async function sessionOf(team, timeout = 20000) {
  const end = Date.now() + timeout;
  while (Date.now() < end) {
    const s = (await (await fetch(ctx.base + 'api/sessions')).json()).find((x) => x.team === team);
    if (s) return s;
    await new Promise((r) => setTimeout(r, 250));
  }
  throw new Error(`no live session of team ${team}`);
}

/**
 * A page of the server's origin that mounts one mission through the API with `config`
 * (as the study page does) in browser context `context`.
 */
async function mountIn(context, config, errors) {
  // A stylesheet has no <link rel=icon>: the browser's request for one is no error of the page.
  await context.route('**/favicon.ico', (r) => r.fulfill({ status: 204 }));
  const page = await openIn(context, 'static/style.css', errors);
  await page.evaluate(async (c) => {
    const { load, Mission } = await import('/static/usar.js');
    await load();
    const box = document.createElement('div');
    box.style.height = '400px';
    document.body.replaceChildren(box);
    globalThis.usarMission = await Mission.create(box, c);
    globalThis.usarMission.start();
  }, config);
  return page;
}

const hostedStep = (page) => page.evaluate(() => Number(document.querySelector('#status')?.dataset.step ?? -1));

test('the API\'s resume key: a page given a seat\'s token takes that seat, and a bad token takes none', async (t) => {
  const browser = await launchBrowser();
  t.after(() => browser.close());
  const errors = [];
  const team = `RES-${process.pid}`;
  const q = `team=${team}&mission=saturn-a&speed=4&planning=0&mission_steps=2000`;
  const annCtx = await browser.newContext(VIEW);
  const ann = await openIn(annCtx, `index.html?mode=play&${q}&role=medic&name=Ann`, errors);
  await ann.locator('#lobby-seats li[data-me=true]').waitFor({ timeout: 30000 });
  const token = await ann.evaluate((k) => sessionStorage.getItem(k), `usar-resume-${team}`);
  assert.ok(token, 'no resume token in sessionStorage');
  // A token the server never issued: refused, and the page joins no seat instead
  // (the lobby is open, so a fresh join would have got one).
  const bad = await mountIn(await browser.newContext(VIEW), { mode: 'play', team, resume: 'not-a-seat', name: 'Bo' }, errors);
  await bad.locator('#notice[data-code=BadResume]').waitFor({ state: 'visible', timeout: 30000 });
  await bad.waitForFunction(() => document.querySelector('#conn')?.dataset.state === 'closed', null, { timeout: 10000 });
  console.log('bad token:', await bad.locator('#notice').textContent());
  await ann.waitForTimeout(500);
  assert.equal(await ann.locator('#lobby-seats li[data-state=connected]').count(), 1, 'the bad token took a seat');
  // Ann starts (AI teammates), then closes the tab; a page of another browser
  // context, with no sessionStorage, given her token takes her seat back.
  await ann.locator('#lobby-start').click();
  await ann.waitForFunction(() => document.querySelector('#status')?.dataset.phase === 'mission', null, { timeout: 30000 });
  const seat = await ann.locator('#conn').getAttribute('data-seat');
  await ann.close();
  const back = await mountIn(await browser.newContext(VIEW), { mode: 'play', team, resume: token, name: 'Ann' }, errors);
  await back.waitForFunction(() => document.querySelector('#conn')?.dataset.state === 'open', null, { timeout: 30000 });
  assert.equal(await back.locator('#role').textContent(), 'medic');
  assert.equal(await back.locator('#conn').getAttribute('data-seat'), seat);
  const s0 = await hostedStep(back);
  await back.waitForFunction((s) => Number(document.querySelector('#status')?.dataset.step) > s, s0, { timeout: 20000 });
  assert.equal(await back.evaluate(() => globalThis.usarMission.config.resume), token);
  await back.evaluate(() => globalThis.usarMission.end());
  assert.deepEqual(errors, []);
});

test('three participants from the study link to the completion code; a fourth waits for the next team', async (t) => {
  const browser = await launchBrowser();
  t.after(() => browser.close());
  const errors = [];
  const tag = `e2e${process.pid}`;
  const config = await (await fetch(ctx.base + 'api/study/test-tiny/config')).json();
  assert.equal(config.name, 'test-tiny');

  const ada = await participant(browser, 'test-tiny', `${tag}ada`, errors);
  assert.equal(await toLobby(ada, { wrongFirst: true, reloads: true }), 'lobby');
  mark('Ada in the lobby');
  const count = ada.page.locator('#lobby-count');
  assert.equal(await count.getAttribute('data-waiting'), '1');
  assert.match(await count.textContent(), /1 of 3/);
  assert.match(await ada.page.locator('#lobby-countdown').textContent(), /\d+:\d\d/);
  await ada.page.screenshot({ path: join(artifacts, 'study-lobby.png') });
  // A reload in the lobby: still the lobby.
  await ada.page.reload();
  await phase(ada.page, 'lobby');

  const bo = await participant(browser, 'test-tiny', `${tag}bo`, errors);
  const cy = await participant(browser, 'test-tiny', `${tag}cy`, errors);
  await Promise.all([toLobby(bo), toLobby(cy)]);
  mark('Bo and Cy through the practice');
  for (const p of [ada, bo, cy]) await phase(p.page, 'mission', 30000);
  const team = await ada.page.evaluate(() => document.body.dataset.team);
  assert.ok(team, 'the mission names its team');
  const roles = await Promise.all([ada, bo, cy].map((p) => p.page.evaluate(() => document.body.dataset.role)));
  assert.deepEqual([...roles].sort(), ['engineer', 'medic', 'transporter']);
  for (const p of [ada, bo, cy]) {
    assert.equal(await p.page.evaluate(() => document.body.dataset.team), team, 'one team');
  }
  mark(`team ${team} in the mission`);

  // A fourth arrives while the team plays: the lobby, for the next team.
  const dan = await participant(browser, 'test-tiny', `${tag}dan`, errors);
  const danAt = await toLobby(dan);
  mark(`Dan: ${danAt}`);
  assert.equal(danAt, 'lobby');
  assert.equal(await dan.page.locator('#lobby-count').getAttribute('data-waiting'), '1');

  const codes = await Promise.all([survey(ada), survey(bo), survey(cy, { dropFirst: true })]);
  mark(`codes ${codes}`);
  assert.deepEqual(codes, ['TINY-COMPLETED', 'TINY-COMPLETED', 'TINY-COMPLETED']);
  assert.equal(await ada.page.locator('#prolific').getAttribute('href'),
    'https://app.prolific.com/submissions/complete?cc=TINY-COMPLETED');
  await ada.page.screenshot({ path: join(artifacts, 'study-done.png') });
  // Dan was not put in the first team, whose mission is over.
  assert.notEqual(await dan.page.evaluate(() => document.body.dataset.team), team);
  // A reload at the end: the code again, not a second run.
  await bo.page.reload();
  await phase(bo.page, 'done');
  assert.equal(await bo.page.locator('#code').textContent(), 'TINY-COMPLETED');
  // After the lobby's timeout, AI teammates fill Dan's team (the study allows it).
  await phase(dan.page, ['mission', 'survey'], 60000);
  mark('Dan in a team with AI teammates');
  assert.notEqual(await dan.page.evaluate(() => document.body.dataset.team), team);
  // The posts the test made the network lose are the only failed requests.
  assert.deepEqual(errors.filter((e) => !/ERR_CONNECTION_RESET/.test(e)), []);
});

test('a participant who closes the tab mid-mission is replaced by an AI teammate and resumes their seat', async (t) => {
  const browser = await launchBrowser();
  t.after(() => browser.close());
  const errors = [];
  const tag = `drop${process.pid}`;
  const ps = [];
  for (const n of ['eve', 'fay', 'gus']) ps.push(await participant(browser, 'test-tiny-long', `${tag}${n}`, errors));
  await Promise.all(ps.map((p) => toLobby(p)));
  for (const p of ps) await phase(p.page, 'mission', 30000);
  const [eve, fay, gus] = ps;
  const team = await eve.page.evaluate(() => document.body.dataset.team);
  // All three connected and playing.
  for (const p of ps) {
    await p.page.waitForFunction(() => document.querySelector('#status')?.dataset.phase === 'mission', null, { timeout: 30000 });
  }
  const live = await sessionOf(team);
  mark(`team ${team}, session ${live.session}`);
  const role = await gus.page.evaluate(() => document.body.dataset.role);
  const seat = await gus.page.locator('#conn').getAttribute('data-seat');

  // Gus closes the tab: the server keeps his seat, and an AI teammate plays it.
  await gus.page.close();
  const waitConnected = async (n) => {
    const end = Date.now() + 20000;
    for (;;) {
      const s = await sessionOf(team);
      if (s.connected === n) return s;
      if (Date.now() > end) throw new Error(`session ${team}: ${s.connected} connected, not ${n}`);
      await new Promise((r) => setTimeout(r, 250));
    }
  };
  await waitConnected(2);
  mark('Gus gone; two connected');
  const s0 = await hostedStep(eve.page);
  await eve.page.waitForFunction((s) => Number(document.querySelector('#status')?.dataset.step) > s + 8, s0, { timeout: 20000 });

  // Back within the grace period, by the same link: the mission, his seat.
  const back = await openIn(gus.context, gus.link, errors);
  await phase(back, 'mission', 30000);
  await back.waitForFunction(() => document.querySelector('#conn')?.dataset.state === 'open', null, { timeout: 30000 });
  assert.equal(await back.evaluate(() => document.body.dataset.role), role);
  assert.equal(await back.locator('#conn').getAttribute('data-seat'), seat);
  const b0 = await hostedStep(back);
  await back.waitForFunction((s) => Number(document.querySelector('#status')?.dataset.step) > s, b0, { timeout: 20000 });
  await waitConnected(3);
  mark('Gus back in his seat');
  await back.screenshot({ path: join(artifacts, 'study-resumed.png') });

  gus.page = back;
  const codes = await Promise.all(ps.map(survey));
  assert.deepEqual(codes, ['TINY-COMPLETED', 'TINY-COMPLETED', 'TINY-COMPLETED']);
  // The session log says who played the seat: an AI while Gus was away, then Gus.
  const file = join(ctx.data, 'sessions', `${live.session}.jsonl`);
  assert.ok(existsSync(file), `no session log at ${file}`);
  const seats = readFileSync(file, 'utf8').trim().split('\n').map((l) => JSON.parse(l))
    .filter((l) => l.msg?.sub_type === 'seat' && String(l.data?.agent) === seat)
    .map((l) => `${l.data.played_by}:${l.data.reason}`);
  console.log(`seat ${seat} in the log: ${seats}`);
  assert.deepEqual(seats.slice(0, 2), ['ai:disconnected', 'human:returned']);
  assert.deepEqual(errors, []);
});
