// End-to-end tests of hosted play (`/play?team=…`, mode=play) and the live spectator
// (`mode=watch&session=ID`) against the real trial server (`usar serve --data DIR
// --spectate`, started by the harness). Each person is a browser context of its own.
// Run: cd tests && node --test e2e/
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { join } from 'node:path';
import { existsSync } from 'node:fs';
import { spawnSync } from 'node:child_process';
import { ctx, artifacts, attr, step, openPage, openIn, launchBrowser, phaseIs } from './harness.mjs';

// Small pages: SwiftShader draws three of them on the same two cores as the server.
const VIEW = { viewport: { width: 640, height: 400 } };

/** A new person: a browser context of their own (own sessionStorage) on a shared browser. */
async function person(browser, path, errors) {
  const context = await browser.newContext(VIEW);
  return openIn(context, path, errors);
}

/** The live session of `team`, from the server's list (`--spectate`). */
async function sessionOf(team, timeout = 20000) {
  const t0 = Date.now();
  while (Date.now() - t0 < timeout) {
    const list = await (await fetch(ctx.base + 'api/sessions')).json();
    const s = list.find((x) => x.team === team);
    if (s) return s;
    await new Promise((r) => setTimeout(r, 200));
  }
  throw new Error(`no live session of team ${team}`);
}

/** `usar replay` on the server's log of session `id` (written when the mission ends). */
async function replayLog(id) {
  const file = join(ctx.data, 'sessions', `${id}.jsonl`);
  let r;
  for (let i = 0; i < 50; i++) {
    if (existsSync(file)) {
      r = spawnSync(ctx.bin, ['replay', file], { encoding: 'utf8' });
      if (r.status === 0) break;
    }
    await new Promise((res) => setTimeout(res, 200));
  }
  assert.ok(r, `no session log at ${file}`);
  assert.equal(r.status, 0, `usar replay ${file} failed: ${r.stderr}`);
  return JSON.parse(r.stdout.trim().split('\n').pop());
}

const seat = (page, role) => page.locator(`#lobby-seats li[data-role=${role}]`);

/** Presses `key` (a marker digit) until the page's own marker count grows (facing a wall refuses it). */
async function placeMarker(page) {
  const mine0 = Number(await attr(page, '#markers', 'data-mine'));
  for (let i = 0; i < 6; i++) {
    await page.keyboard.press('1');
    try {
      await page.waitForFunction((m) => Number(document.querySelector('#markers')?.dataset.mine) > m, mine0, { timeout: 1500 });
      return Number(await attr(page, '#markers', 'data-count'));
    } catch {
      await page.keyboard.press('d');
      await page.waitForTimeout(300);
    }
  }
  throw new Error('no marker was placed');
}

test('hosted play: three people in a lobby, markers and chat, a reload resumes, the log replays', async (t) => {
  const browser = await launchBrowser();
  t.after(() => browser.close());
  const team = `E2E-${process.pid}`;
  const t0 = Date.now();
  const mark = (what) => console.log(`${((Date.now() - t0) / 1000).toFixed(1)} s: ${what}`);
  const q = `team=${team}&mission=saturn-a&speed=12&planning=0&mission_steps=2400`;
  const errors = [];

  // Ada creates the team as the medic; the share link redirects to the page.
  const ada = await person(browser, `play?${q}&role=medic&name=Ada`, errors);
  assert.match(ada.url(), /index\.html\?mode=play&team=/);
  await seat(ada, 'medic').and(ada.locator('[data-me=true]')).waitFor({ timeout: 30000 });
  assert.equal(await ada.locator('#role').textContent(), 'medic');
  assert.equal(await attr(ada, '#status', 'data-phase'), 'lobby');
  assert.equal(await ada.locator('#lobby-start').isVisible(), true);

  mark('Bo joins without ');
  // Bo joins without a role, then moves to the free transporter seat.
  const bo = await person(browser, `play?${q}&name=Bo`, errors);
  await bo.locator('#lobby-seats li[data-me=true]').waitFor({ timeout: 30000 });
  await seat(ada, 'medic').waitFor();
  await ada.waitForFunction(() => document.querySelectorAll('#lobby-seats li[data-state=connected]').length === 2, null, { timeout: 10000 });
  await bo.locator('button[data-take=transporter]').click();
  await bo.waitForFunction(() => document.querySelector('#role')?.textContent === 'transporter', null, { timeout: 10000 });
  await seat(ada, 'transporter').and(ada.locator('[data-state=connected]')).waitFor({ timeout: 10000 });
  assert.match(await ada.locator('#lobby-note').textContent(), /2 of 3 players here/);
  await ada.screenshot({ path: join(artifacts, 'hosted-lobby.png') });

  mark('Cy takes the engi');
  // Cy takes the engineer's seat: three people, so the mission starts by itself.
  const cy = await person(browser, `play?${q}&role=engineer&name=Cy`, errors);
  for (const p of [ada, bo, cy]) await phaseIs(p, 'mission', 30000);
  assert.equal(await cy.locator('#role').textContent(), 'engineer');
  assert.equal(await ada.locator('#lobby-start').isVisible(), false, 'Start is gone once the mission runs');
  const live = await sessionOf(team);
  console.log('session', JSON.stringify(live));

  mark('Ada places a mark');
  // Ada places a marker: Bo and Cy see it on their shared map.
  const count = await placeMarker(ada);
  for (const p of [bo, cy]) {
    await p.waitForFunction((n) => Number(document.querySelector('#markers')?.dataset.count) >= n, count, { timeout: 10000 });
  }
  mark('Ada chats');
  // Ada chats: the others read it.
  await ada.locator('#chat-input').fill('critical victim in the north wing');
  await ada.locator('#chat-input').press('Enter');
  for (const p of [bo, cy]) {
    await p.locator('#chat-log li', { hasText: 'critical victim in the north wing' }).waitFor({ timeout: 10000 });
  }
  assert.equal(await attr(ada, '#chat-input', 'data-posted'), 'server');
  mark('Quick chat');
  // Quick chat, when the server offers it: a button sends its command.
  const quick = bo.locator('#quick-chat button');
  if (await quick.count()) {
    const before = await ada.locator('#chat-log li').count();
    await quick.first().click();
    await ada.waitForFunction((n) => document.querySelectorAll('#chat-log li').length > n, before, { timeout: 10000 });
  }
  mark('The lag indicator');
  // The lag indicator measures the round trip.
  await bo.waitForFunction(() => document.querySelector('#lag')?.dataset.rttMs !== undefined, null, { timeout: 10000 });
  console.log('lag:', await bo.locator('#lag').textContent());
  await cy.screenshot({ path: join(artifacts, 'hosted-mission.png') });

  mark('Cy reloads mid-mi');
  // Cy reloads mid-mission: the same seat, frames keep coming, the map remembers.
  const seatBefore = await attr(cy, '#conn', 'data-seat');
  const stepBefore = await step(cy);
  await cy.reload();
  try {
    await cy.waitForFunction(() => document.querySelector('#conn')?.dataset.state === 'open', null, { timeout: 30000 });
    await cy.waitForFunction((s) => Number(document.querySelector('#status')?.dataset.step) > s, stepBefore, { timeout: 30000 });
  } catch (e) {
    console.log('after the reload:', await cy.locator('#conn').textContent(), '|', await cy.locator('#notice').textContent(),
      '|', await cy.locator('#status').textContent());
    throw e;
  }
  assert.equal(await cy.locator('#role').textContent(), 'engineer');
  assert.equal(await attr(cy, '#conn', 'data-seat'), seatBefore);
  const recalled = Number(await attr(cy, '#conn', 'data-recalled'));
  assert.ok(recalled > 0, 'the resumed page got no memory back');
  console.log(`reload resumed seat ${seatBefore} at step ${await step(cy)}, ${recalled} cells remembered`);
  const s1 = await step(cy);
  await cy.waitForFunction((s) => Number(document.querySelector('#status')?.dataset.step) > s + 8, s1, { timeout: 20000 });

  mark('A fourth person');
  // A fourth person is told the team is full.
  const dan = await openPage(`index.html?mode=play&team=${team}&name=Dan`);
  await dan.locator('#notice').waitFor({ state: 'visible', timeout: 20000 });
  const full = await dan.locator('#notice').textContent();
  console.log('fourth person:', full);
  assert.match(full, /full|taken|running|started/i);
  await dan.close();

  mark('To the end');
  // To the end: every page shows the end screen with the same score, which the
  // server's log replays to.
  for (const p of [ada, bo, cy]) await p.locator('#end').waitFor({ state: 'visible', timeout: 120000 });
  const scores = await Promise.all([ada, bo, cy].map(async (p) => (await p.locator('#final-score').textContent()).trim()));
  assert.equal(new Set(scores).size, 1, `pages disagree: ${scores}`);
  await ada.screenshot({ path: join(artifacts, 'hosted-end.png') });
  const summary = await replayLog(live.session);
  console.log('replay', JSON.stringify(summary), 'pages', scores[0]);
  assert.equal(summary.ok, true);
  assert.equal(String(summary.score), scores[0]);
  assert.equal(summary.steps, 2400);
  assert.deepEqual(errors, []);
});

test('hosted play: chat is shown as text, never as markup; a second tab on a seat is refused', async (t) => {
  const browser = await launchBrowser();
  t.after(() => browser.close());
  const team = `XSS-${process.pid}`;
  const q = `team=${team}&mission=saturn-a&speed=4&planning=0&mission_steps=2000`;
  const errors = [];
  const a = await person(browser, `play?${q}&role=medic&name=Ann`, errors);
  await a.locator('#lobby-seats li[data-me=true]').waitFor({ timeout: 30000 });
  const b = await person(browser, `play?${q}&role=engineer&name=Ben`, errors);
  await b.locator('#lobby-seats li[data-me=true]').waitFor({ timeout: 30000 });
  // Start now: an AI teammate takes the free seat.
  await a.locator('#lobby-start').click();
  for (const p of [a, b]) await phaseIs(p, 'mission', 30000);
  const payload = '<img src=x onerror=window.__pwned=1>';
  await a.locator('#chat-input').fill(payload);
  await a.locator('#chat-input').press('Enter');
  for (const p of [a, b]) {
    const li = p.locator('#chat-log li', { hasText: payload });
    await li.waitFor({ timeout: 10000 });
    assert.ok((await li.first().textContent()).includes(payload));
    assert.equal(await p.locator('#chat-log img').count(), 0, 'the chat made an element');
    assert.equal(await p.evaluate(() => window.__pwned), undefined);
  }
  // A second tab on Ann's seat (a duplicated tab copies sessionStorage, and so the
  // resume token) is refused with the server's reason; Ann keeps her seat.
  const key = `usar-resume-${team}`;
  const token = await a.evaluate((k) => sessionStorage.getItem(k), key);
  assert.ok(token, 'no resume token in sessionStorage');
  const twin = await browser.newContext(VIEW);
  await twin.addInitScript(([k, v]) => sessionStorage.setItem(k, v), [key, token]);
  const a2 = await openIn(twin, `index.html?mode=play&${q}&role=medic&name=Ann`, errors);
  await a2.locator('#notice').waitFor({ state: 'visible', timeout: 30000 });
  const twinText = await a2.locator('#notice').textContent();
  console.log('second tab:', twinText);
  assert.match(twinText, /taken/);
  assert.equal(await attr(a2, '#conn', 'data-state'), 'closed');
  assert.equal(await attr(a, '#conn', 'data-state'), 'open', 'the first tab lost its seat');
  const s0 = await step(a);
  await a.waitForFunction((s) => Number(document.querySelector('#status')?.dataset.step) > s, s0, { timeout: 10000 });
  await a.locator('#leave').click();
  await a.waitForFunction(() => document.querySelector('#conn')?.dataset.state === 'closed', null, { timeout: 10000 });
  assert.deepEqual(errors, []);
});

test('a page of another protocol version is told so, not left hanging', async () => {
  // The server's own answer, to a raw WebSocket from a page on its origin.
  const raw = await openPage('static/style.css');
  const reply = await raw.evaluate((url) => new Promise((resolve) => {
    const ws = new WebSocket(url);
    const got = {};
    ws.onopen = () => ws.send(JSON.stringify({ type: 'hello', protocol: 1, team: 'VER', name: 'x' }));
    ws.onmessage = (e) => { got.message = JSON.parse(e.data); };
    ws.onclose = (e) => resolve({ ...got, closed: e.code });
    setTimeout(() => resolve({ ...got, timeout: true }), 10000);
  }), ctx.base.replace(/^http/, 'ws') + 'ws');
  console.log('server reply to protocol 1:', JSON.stringify(reply));
  assert.equal(reply.message?.type, 'error');
  assert.equal(reply.message?.code, 'version_mismatch');
  assert.ok(reply.closed, 'the server did not close the connection');
  await raw.close();
  // The page, claiming version 1 (`protocol=` exists for this test), says it in words.
  const errors = [];
  const page = await openPage(`index.html?mode=play&team=VER-${process.pid}&protocol=1`, errors);
  await page.locator('#notice').waitFor({ state: 'visible', timeout: 20000 });
  const text = await page.locator('#notice').textContent();
  console.log('page:', text);
  assert.match(text, /This page speaks protocol version 1; the server speaks version \d+\. Reload the page/);
  assert.equal(await attr(page, '#notice', 'data-code'), 'VersionMismatch');
  assert.equal(await attr(page, '#conn', 'data-state'), 'closed');
  await page.waitForTimeout(1500);
  assert.equal(await attr(page, '#conn', 'data-state'), 'closed', 'the page retried a version mismatch');
  await page.close();
});

test('spectator: mode=watch&session=ID follows a live session to its end', async (t) => {
  const browser = await launchBrowser();
  t.after(() => browser.close());
  const team = `SPEC-${process.pid}`;
  const errors = [];
  const p = await person(browser, `play?team=${team}&mission=saturn-a&speed=8&planning=0&mission_steps=1200&role=medic&name=Pat`, errors);
  await p.locator('#lobby-seats li[data-me=true]').waitFor({ timeout: 30000 });
  await p.locator('#lobby-start').click();
  await phaseIs(p, 'mission', 30000);
  const live = await sessionOf(team);
  const w = await openPage(`index.html?mode=watch&session=${live.session}`, errors);
  await w.waitForFunction(() => Number(document.querySelector('#status')?.dataset.step) > 0, null, { timeout: 30000 });
  assert.equal(await attr(w, '#watch-source', 'data-source'), 'live');
  const s0 = await step(w);
  await w.waitForFunction((s) => Number(document.querySelector('#status')?.dataset.step) > s + 20, s0, { timeout: 30000 });
  // The spectator is at most a little behind the player.
  const behind = (await step(p)) - (await step(w));
  console.log(`spectator at step ${await step(w)}, ${behind} behind the player`);
  await w.locator('#follow').selectOption('0');
  await w.waitForTimeout(500);
  await w.screenshot({ path: join(artifacts, 'watch-live.png') });
  await p.locator('#end').waitFor({ state: 'visible', timeout: 120000 });
  await w.locator('#end').waitFor({ state: 'visible', timeout: 30000 });
  const score = (await p.locator('#final-score').textContent()).trim();
  assert.equal((await w.locator('#final-score').textContent()).trim(), score);
  assert.equal(await step(w), 1200);
  const summary = await replayLog(live.session);
  assert.equal(String(summary.score), score);
  assert.deepEqual(errors, []);
  await w.close();
});
