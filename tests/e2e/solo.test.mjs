// End-to-end tests of solo mode in Debian's Chromium (WebGL2 via SwiftShader).
// Needs: target/{release,debug}/usar built, static/pkg built (scripts/build-web.sh),
// `npm install` in tests/. Run: cd tests && node --test e2e/
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { spawnSync } from 'node:child_process';
import { join } from 'node:path';
import { tmpdir } from 'node:os';
import { ctx, artifacts, attr, step, openPage, phaseIs, pixelAt } from './harness.mjs';

test('start screen without mode', async () => {
  const page = await openPage('index.html');
  await page.locator('#start').waitFor({ state: 'visible', timeout: 30000 });
  assert.equal(await page.locator('#start select[name=role] option').count(), 3);
  await page.close();
});

test('solo mode: planning, mission, keys move the player, chat', async () => {
  const errors = [];
  const t0 = Date.now();
  const page = await openPage('index.html?mode=solo&mission=saturn-a&role=medic&seed=1&speed=40', errors);
  await page.waitForFunction(() => document.querySelector('#status')?.dataset.phase === 'planning', null, { timeout: 30000 });
  await page.waitForFunction(() => document.querySelector('#perf')?.dataset.firstFrameMs, null, { timeout: 30000 });
  const firstFrame = Number(await attr(page, '#perf', 'data-first-frame-ms'));
  console.log(`first frame at ${firstFrame} ms after navigation start (wall ${Date.now() - t0} ms)`);
  assert.equal(await page.locator('#backend').textContent(), 'webgl2');
  assert.equal(await page.locator('#role').textContent(), 'medic');
  assert.equal(await attr(page, '#ai-note', 'data-ai'), 'agents', 'AI teammates should be playing');

  // Planning (480 steps) passes at 40x in about 3 s.
  await page.waitForFunction(() => document.querySelector('#status')?.dataset.phase === 'mission', null, { timeout: 30000 });
  await page.screenshot({ path: join(artifacts, 'solo-start.png') });

  // Chat: typed keys go to the chat, not to the player.
  const before = await attr(page, '#pose', 'data-cell');
  const beforeDir = await attr(page, '#pose', 'data-dir');
  await page.keyboard.press('Enter');
  assert.equal(await page.evaluate(() => document.activeElement.id), 'chat-input');
  await page.keyboard.type('wwwddd heading to the left wing');
  await page.keyboard.press('Enter');
  await page.locator('#chat-log li', { hasText: 'heading to the left wing' }).waitFor({ timeout: 5000 });
  await page.waitForTimeout(300);
  assert.equal(await attr(page, '#chat-input', 'data-posted'), 'team', 'chat reached the AI team board');
  assert.equal(await attr(page, '#pose', 'data-cell'), before, 'typing in chat moved the player');
  assert.equal(await attr(page, '#pose', 'data-dir'), beforeDir, 'typing in chat turned the player');

  // Keys: turn and walk until the cell changes (the start cell may face a wall).
  const step0 = Number(await attr(page, '#status', 'data-step'));
  let moved = false;
  for (let i = 0; i < 8 && !moved; i++) {
    for (let k = 0; k < 4; k++) {
      await page.keyboard.press('w');
      await page.waitForTimeout(120);
    }
    moved = (await attr(page, '#pose', 'data-cell')) !== before;
    if (!moved) {
      await page.keyboard.press('d');
      await page.waitForTimeout(120);
    }
  }
  assert.ok(moved, 'W/D never moved the player');
  for (let k = 0; k < 3; k++) {
    await page.keyboard.press('w');
    await page.waitForTimeout(120);
  }
  assert.ok(Number(await attr(page, '#status', 'data-step')) > step0, 'clock did not advance');

  // Markers: a digit key places one on the faced cell (refused when facing a wall: turn and retry).
  assert.ok(Number(await attr(page, '#room-labels', 'data-count')) > 10, 'room names on the map');
  const mine0 = Number(await attr(page, '#markers', 'data-mine'));
  let placed = false;
  for (let i = 0; i < 4 && !placed; i++) {
    await page.keyboard.press('1');
    await page.waitForTimeout(300);
    placed = Number(await attr(page, '#markers', 'data-mine')) === mine0 + 1;
    if (!placed) {
      await page.keyboard.press('d');
      await page.waitForTimeout(200);
    }
  }
  assert.ok(placed, 'marker key 1 never placed a marker');
  // The marker shows on the dynamic map in the placer's colour (red, medic). Turn away first:
  // the heading tick in front of the player is drawn in the same colour.
  await page.keyboard.press('a');
  await page.waitForTimeout(150);
  await page.keyboard.press('a');
  await page.waitForTimeout(400);
  const mx = Number(await attr(page, '#markers', 'data-last-x'));
  const my = Number(await attr(page, '#markers', 'data-last-y'));
  const box = await page.locator('#view').boundingBox();
  const [r, g, b] = await pixelAt(page, box.x + mx, box.y + my);
  console.log(`marker at ${await attr(page, '#markers', 'data-last-cell')} drawn at (${mx}, ${my}): rgb ${r},${g},${b}`);
  assert.ok(r > 150 && r > g + 60 && r > b + 60, `marker pixel is not medic red: ${r},${g},${b}`);
  await page.screenshot({ path: join(artifacts, 'solo-marker.png') });

  // The AI teammates move on their own during the mission (seen as score/chat or nothing yet;
  // only their chat is observable without leaking their positions).
  const aiLines = await page.locator('#chat-log li:not([data-from$="(you)"])').count();
  console.log(`AI chat lines so far: ${aiLines}`);
  // Turn away from whatever blocked the last step so the picture shows more than one wall.
  await page.keyboard.press('a');
  await page.waitForTimeout(500);
  await page.screenshot({ path: join(artifacts, 'solo.png') });
  const perf = await page.locator('#perf').evaluate((e) => ({ ...e.dataset }));
  console.log('perf', JSON.stringify(perf));
  assert.deepEqual(errors, []);
  await page.close();
});

test('blackout: the HUD shows the markers of the player\'s frame, not the simulator\'s', async () => {
  // Saturn D goes dark 540 s into the mission (for 120 s): the shared marker map is hidden.
  const errors = [];
  const page = await openPage('index.html?mode=solo&mission=saturn-d&role=medic&seed=6&speed=100', errors);
  await phaseIs(page, 'mission');
  assert.equal(await attr(page, '#status', 'data-blackout'), 'false');
  let placed = false;
  for (let i = 0; i < 6 && !placed; i++) {
    await page.keyboard.press('1');
    await page.waitForTimeout(200);
    placed = Number(await attr(page, '#markers', 'data-mine')) >= 1;
    if (!placed) {
      await page.keyboard.press('d');
      await page.waitForTimeout(150);
    }
  }
  assert.ok(placed, 'marker key 1 never placed a marker');
  assert.equal(await attr(page, '#status', 'data-blackout'), 'false', 'placed during the blackout');
  // Read the HUD in the first animation frame of the blackout.
  const dark = await page.waitForFunction(() => {
    const s = document.querySelector('#status');
    const m = document.querySelector('#markers');
    return s.dataset.blackout === 'true'
      && { count: m.dataset.count, mine: m.dataset.mine, blackout: m.dataset.blackout, text: m.textContent };
  }, null, { timeout: 60000, polling: 'raf' }).then((h) => h.jsonValue());
  console.log('HUD markers during the blackout', JSON.stringify(dark));
  assert.deepEqual(dark, { count: '0', mine: '0', blackout: 'true', text: 'hidden (blackout)' });
  // When the lights come back, so does the marker map.
  await page.waitForFunction(() => document.querySelector('#status')?.dataset.blackout === 'false', null, { timeout: 60000 });
  await page.waitForTimeout(100);
  assert.notEqual(await page.locator('#markers').textContent(), 'hidden (blackout)');
  assert.equal(await attr(page, '#markers', 'data-blackout'), 'false');
  assert.deepEqual(errors, []);
  await page.close();
});

test('frame time at 1x (measured, reported)', async () => {
  const page = await openPage('index.html?mode=solo&mission=saturn-a&role=engineer&seed=2');
  await page.waitForFunction(() => Number(document.querySelector('#perf')?.dataset.frames) >= 120, null, { timeout: 60000 });
  const perf = await page.locator('#perf').evaluate((e) => ({ ...e.dataset }));
  console.log('perf at 1x', JSON.stringify(perf));
  assert.ok(Number(perf.frameMsAvg) > 0);
  await page.close();
});

test('lost WebGL context: the renderer is recreated and the mission goes on', async () => {
  const errors = [];
  const page = await openPage('index.html?mode=solo&mission=saturn-a&role=transporter&seed=3&speed=20', errors);
  await phaseIs(page, 'planning');
  await page.waitForFunction(() => Number(document.querySelector('#perf')?.dataset.drawn) >= 20, null, { timeout: 30000 });
  const lost = await page.evaluate(() => {
    const gl = document.querySelector('#view').getContext('webgl2');
    const ext = gl && gl.getExtension('WEBGL_lose_context');
    if (!ext) return false;
    ext.loseContext();
    return true;
  });
  assert.ok(lost, 'WEBGL_lose_context is available');
  await page.waitForFunction(() => Number(document.querySelector('#perf')?.dataset.contextRestores) >= 1, null, { timeout: 30000 });
  const s0 = await step(page);
  const d0 = Number(await attr(page, '#perf', 'data-drawn'));
  await page.waitForFunction(([s, d]) => {
    const st = Number(document.querySelector('#status').dataset.step);
    const dr = Number(document.querySelector('#perf').dataset.drawn);
    return st > s + 20 && dr > d + 20;
  }, [s0, d0], { timeout: 30000 });
  assert.equal(await attr(page, '#perf', 'data-context-losses'), '1');
  await page.screenshot({ path: join(artifacts, 'solo-after-context-loss.png') });
  assert.deepEqual(errors.filter((e) => !/context/i.test(e)), []);
  await page.close();
});

test('a whole mission at high speed: the downloaded session log replays natively to the same score', async () => {
  const errors = [];
  const page = await openPage('index.html?mode=solo&mission=saturn-a&role=transporter&seed=4&speed=1000', errors);
  await phaseIs(page, 'ended', 400000);
  await page.locator('#end').waitFor({ state: 'visible' });
  const score = (await page.locator('#score').textContent()).trim();
  assert.equal((await page.locator('#final-score').textContent()).trim(), score);
  await page.screenshot({ path: join(artifacts, 'solo-end.png') });
  const [download] = await Promise.all([
    page.waitForEvent('download'),
    page.locator('#download-log').click(),
  ]);
  assert.match(download.suggestedFilename(), /\.jsonl$/);
  const file = join(tmpdir(), `usar-e2e-${process.pid}.jsonl`);
  await download.saveAs(file);
  const r = spawnSync(ctx.bin, ['replay', file], { encoding: 'utf8' });
  assert.equal(r.status, 0, `usar replay failed: ${r.stderr}`);
  const summary = JSON.parse(r.stdout.trim().split('\n').pop());
  console.log('replay', JSON.stringify(summary), 'page score', score);
  assert.ok(Number(score) > 0, 'the AI medic and engineer score while the idle transporter waits');
  assert.equal(String(summary.score), score);
  assert.equal(summary.ok, true);
  assert.deepEqual(errors, []);
  await page.close();
});
