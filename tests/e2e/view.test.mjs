// End-to-end tests of the first-person view and HUD (issue 14) in Debian's Chromium
// (WebGL2 via SwiftShader). Scripted scenes (`mode=scene`: a known mission, seed and
// pose in front of a victim, rubble, a door, a zone, a teammate) are screenshotted to
// tests/artifacts/view-*.png and checked by sampling pixel colours where the page says
// the thing in front is drawn (`#view[data-probe-front]`, `[data-probe-floor]`), not by
// a human eye. Also: the target line and its refusals, the colour-blind palette, the
// transporter's beeps (an AudioContext only after a user gesture, the on-screen cue,
// mute), the map's last-seen victims and zoom, the key help and the guided tutorial.
// Needs what solo.test.mjs needs. Run: cd tests && node --test e2e/view.test.mjs
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { join } from 'node:path';
import { ctx, artifacts, attr, openPage, phaseIs, pixelAt } from './harness.mjs';

/** Opens a scene and waits for its first frame; the page, its errors and canvas box. */
async function scene(kind, { role = 'medic', mission = 'training', seed = 1, extra = '' } = {}) {
  const errors = [];
  const page = await openPage(
    `index.html?mode=scene&mission=${mission}&role=${role}&seed=${seed}&scene=${kind}${extra}`, errors);
  await page.waitForFunction(() => document.querySelector('#perf')?.dataset.firstFrameMs, null, { timeout: 30000 });
  await page.waitForFunction(() => document.querySelector('#view')?.dataset.probeFront, null, { timeout: 10000 });
  // A few frames, so the picture is the settled one.
  await page.waitForTimeout(400);
  const box = await page.locator('#view').boundingBox();
  return { page, errors, box };
}

/** The DOM overlays over the view; hidden while pixels are sampled (screenshots keep them). */
const OVERLAYS = '#target, #keys, #role-card, #crosshair, #fp-labels, #cue, #tutorial, #map-notes, #room-labels, #side';

/** RGB where probe `name` (`front` or `floor`) of the scene is drawn, under the overlays. */
async function probe(s, name) {
  await s.page.evaluate((sel) => document.querySelectorAll(sel).forEach((e) => { e.style.visibility = 'hidden'; }), OVERLAYS);
  try {
    return await probeRaw(s, name);
  } finally {
    await s.page.evaluate((sel) => document.querySelectorAll(sel).forEach((e) => { e.style.visibility = ''; }), OVERLAYS);
  }
}

async function probeRaw(s, name) {
  const v = await attr(s.page, '#view', `data-probe-${name}`);
  assert.ok(v, `no probe ${name}`);
  const [x, y] = v.split(',').map(Number);
  assert.ok(x > s.box.width * 0.4 && x < s.box.width && y > 0 && y < s.box.height, `probe ${name} at ${v} is off the view`);
  return pixelAt(s.page, s.box.x + x, s.box.y + y);
}

const spread = ([r, g, b]) => Math.max(r, g, b) - Math.min(r, g, b);
const targetText = (page) => attr(page, '#target', 'data-text');

test('scene: a victim, coloured by what the role may know, with the target line', async () => {
  const s = await scene('victim');
  await s.page.screenshot({ path: join(artifacts, 'view-victim.png') });
  const text = await targetText(s.page);
  console.log('medic in front of a victim:', text);
  assert.equal(await attr(s.page, '#target', 'data-object'), 'victim');
  assert.match(text, /^Victim (A|B|C) .*untreated · Space: stabilize/);
  const medic = await probe(s, 'front');
  console.log('victim as the medic sees it', medic);
  // Victim colours (yellow A, orange B, magenta C) are bright and saturated, red highest.
  assert.ok(spread(medic) > 60 && medic[0] >= medic[1] && medic[0] >= medic[2], `not a victim colour: ${medic}`);
  // The crosshair is over the view, and the target line says where the cell in front is.
  assert.ok(await s.page.locator('#crosshair').isVisible());
  assert.ok(Number(await attr(s.page, '#target', 'data-x')) > s.box.width * 0.4);
  assert.deepEqual(s.errors, []);
  await s.page.close();

  // The engineer sees the same victim; a regular one without its type (white), a critical one as critical.
  const e = await scene('victim', { role: 'engineer' });
  await e.page.screenshot({ path: join(artifacts, 'view-victim-engineer.png') });
  const etext = await targetText(e.page);
  console.log('engineer in front of the victim:', etext);
  assert.match(etext, /Space: only the medic stabilizes victims/);
  const engineer = await probe(e, 'front');
  console.log('victim as the engineer sees it', engineer);
  if (/type unknown/.test(etext)) {
    assert.ok(spread(engineer) < 40 && engineer[0] > 120, `a regular victim of unknown type should be white: ${engineer}`);
  } else {
    assert.match(text, /^Victim C/);
  }
  await e.page.close();
});

test('scene: rubble, and why Space did nothing', async () => {
  const s = await scene('rubble');
  await s.page.screenshot({ path: join(artifacts, 'view-rubble.png') });
  const text = await targetText(s.page);
  console.log('medic in front of rubble:', text);
  assert.match(text, /^Rubble, \d high · Space: only the engineer clears rubble/);
  const rubble = await probe(s, 'front');
  console.log('rubble', rubble);
  assert.ok(spread(rubble) < 30 && rubble[0] > 45, `rubble is not grey: ${rubble}`);
  // Space as the medic: refused, and the line says why.
  await s.page.locator('#view').focus();
  await s.page.keyboard.press(' ');
  await s.page.waitForFunction(() => document.querySelector('#target')?.dataset.refusal, null, { timeout: 5000 });
  assert.equal(await attr(s.page, '#target', 'data-refusal'), 'Space did nothing: your role cannot do that here');
  assert.match(await s.page.locator('#target .refusal').textContent(), /did nothing/);
  assert.deepEqual(s.errors, []);
  await s.page.close();

  // The engineer clears it, one block a press.
  const e = await scene('rubble', { role: 'engineer' });
  const before = await targetText(e.page);
  assert.match(before, /Space: clear rubble/);
  const h = Number(before.match(/Rubble, (\d) high/)[1]);
  await e.page.keyboard.press(' ');
  await e.page.waitForFunction((t) => document.querySelector('#target')?.dataset.text !== t, before, { timeout: 5000 });
  const after = await targetText(e.page);
  console.log('after one press:', after);
  assert.ok(h === 1 ? !/^Rubble/.test(after) : after.startsWith(`Rubble, ${h - 1} high`), after);
  assert.equal(await attr(e.page, '#target', 'data-refusal'), '');
  await e.page.close();
});

test('scene: a door and an evacuation zone with its letter', async () => {
  const d = await scene('door');
  await d.page.screenshot({ path: join(artifacts, 'view-door.png') });
  assert.match(await targetText(d.page), /^Open door/);
  const door = await probe(d, 'front');
  console.log('door threshold', door);
  // Wood: red over green over blue.
  assert.ok(door[0] > door[1] && door[1] > door[2] && door[0] - door[2] > 25, `not a wooden threshold: ${door}`);
  await d.page.close();

  const z = await scene('zone');
  await z.page.screenshot({ path: join(artifacts, 'view-zone.png') });
  const text = await targetText(z.page);
  console.log('in front of a zone:', text);
  const letter = text.match(/^Evacuation zone (A|B|C)/)?.[1];
  assert.ok(letter, text);
  const floor = await probe(z, 'floor');
  console.log(`zone ${letter} floor`, floor);
  const [r, g, b] = floor;
  assert.ok(spread(floor) > 25, `zone floor is not coloured: ${floor}`);
  if (letter === 'A') assert.ok(r > b + 20 && g > b + 20, `zone A is not yellow: ${floor}`);
  if (letter === 'B') assert.ok(r > g && g > b, `zone B is not orange: ${floor}`);
  if (letter === 'C') assert.ok(r > g && b > g, `zone C is not magenta: ${floor}`);
  // The zone's letter is drawn on the floor, white: the middle pixel of A and B is lit (C's is not).
  const front = await probe(z, 'front');
  console.log('zone letter', front);
  if (letter !== 'C') assert.ok(spread(front) < 40 && Math.min(...front) > 180, `no white letter at the middle: ${front}`);
  await z.page.close();
});

test('scene: a teammate as a figure in its role colour, named above', async () => {
  const s = await scene('teammate');
  await s.page.screenshot({ path: join(artifacts, 'view-teammate.png') });
  await s.page.waitForFunction(() => Number(document.querySelector('#fp-labels')?.dataset.count) >= 1, null, { timeout: 5000 });
  // Seat 1 of a medic's team is the engineer (blue).
  assert.ok((await s.page.locator('#fp-labels span').allTextContents()).includes('engineer'));
  const torso = await probe(s, 'front');
  console.log('engineer torso', torso);
  assert.ok(torso[2] > torso[0] + 40 && torso[2] > torso[1] + 20, `not engineer blue: ${torso}`);
  await s.page.close();
});

test('palette=cb: the colour-blind-safe colours', async () => {
  const std = await scene('teammate');
  const a = await probe(std, 'front');
  await std.page.close();
  const cb = await scene('victim', { extra: '&palette=cb' });
  assert.equal(await cb.page.locator('#game').evaluate((e) => e.classList.contains('palette-cb')), true);
  await cb.page.close();
  const s = await scene('teammate', { extra: '&palette=cb' });
  await s.page.screenshot({ path: join(artifacts, 'view-teammate-cb.png') });
  const b = await probe(s, 'front');
  console.log('engineer torso, standard and cb', a, b);
  // Okabe–Ito blue (0, 114, 178) is still blue, with no red and less blue than the
  // standard (51, 102, 242).
  assert.ok(b[2] > b[0] + 40, `cb engineer is not blue: ${b}`);
  assert.ok(b[0] < a[0] - 10 && b[2] < a[2] - 15, `cb blue ${b} vs standard ${a}`);
  await s.page.close();
});

test('beeps: no AudioContext before a gesture; one or two beeps and a cue on a signal plate', async () => {
  const errors = [];
  const page = await ctx.browser.newPage();
  page.on('pageerror', (e) => errors.push(String(e)));
  page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
  // Count the audio contexts the page makes.
  await page.addInitScript(() => {
    const Real = window.AudioContext;
    window.__audioContexts = 0;
    window.AudioContext = class extends Real {
      constructor(...a) { super(...a); window.__audioContexts += 1; }
    };
  });
  await page.goto(ctx.base + 'index.html?mode=scene&mission=saturn-a&role=transporter&seed=1&scene=signal');
  await page.waitForFunction(() => document.querySelector('#view')?.dataset.probeFront, null, { timeout: 30000 });
  await page.waitForTimeout(500);
  assert.equal(await page.evaluate(() => window.__audioContexts), 0, 'an AudioContext before any gesture');
  assert.equal(await attr(page, '#mute', 'data-audio'), 'locked');
  assert.equal(await page.locator('#cue').isVisible(), false);
  assert.match(await targetText(page), /^Signal plate/);
  // W: the first gesture (sound unlocks) and a step onto the plate.
  await page.keyboard.press('w');
  await page.waitForFunction(() => !document.querySelector('#cue')?.hidden, null, { timeout: 5000 });
  assert.equal(await page.evaluate(() => window.__audioContexts), 1);
  assert.equal(await attr(page, '#mute', 'data-audio'), 'ready');
  const beeps = Number(await attr(page, '#cue', 'data-beeps'));
  const result = await attr(page, '#cue', 'data-result');
  const cue = await page.locator('#cue').textContent();
  console.log(`signal: ${result}, ${beeps} beep(s): ${cue}`);
  assert.ok((result === 'regular_victim' && beeps === 1) || (result === 'critical_victim' && beeps === 2), `${result} ${beeps}`);
  assert.match(cue, beeps === 1 ? /\(beep\): regular victim in / : /\(beep beep\): critical victim in /);
  await page.waitForFunction((n) => Number(document.querySelector('#mute')?.dataset.played) === n, beeps, { timeout: 3000 });
  await page.screenshot({ path: join(artifacts, 'view-signal.png') });
  // Mute: M and the button toggle it.
  await page.keyboard.press('m');
  assert.equal(await attr(page, '#mute', 'data-muted'), 'true');
  assert.equal(await page.locator('#mute').textContent(), 'Sound off');
  await page.locator('#mute').click();
  assert.equal(await attr(page, '#mute', 'data-muted'), 'false');
  assert.deepEqual(errors, []);
  await page.close();
});

test('the map: victims as last seen with their age, and mouse-wheel zoom', async () => {
  const s = await scene('victim');
  const { page, box } = s;
  assert.ok(Number(await attr(page, '#room-labels', 'data-count')) > 0, 'room names on the map');
  // Turn away from the victim and let a second pass (four steps).
  for (const k of ['a', 'a', ' ', ' ']) {
    await page.keyboard.press(k);
    await page.waitForTimeout(120);
  }
  await page.waitForFunction(() => Number(document.querySelector('#map-notes')?.dataset.count) >= 1, null, { timeout: 5000 });
  const notes = await page.locator('#map-notes span').allTextContents();
  console.log('map notes', notes);
  assert.ok(notes.every((n) => /^\d+(s|m) ago$/.test(n)), notes.join(','));
  // Zoom in with the wheel over the map (left part of the canvas), not over the view.
  await page.mouse.move(box.x + box.width * 0.7, box.y + box.height * 0.3);
  await page.mouse.wheel(0, -300);
  await page.waitForTimeout(100);
  assert.equal(await attr(page, '#view', 'data-zoom'), null, 'the wheel over the view zoomed the map');
  await page.mouse.move(box.x + box.width * 0.2, box.y + box.height * 0.3);
  await page.mouse.wheel(0, -300);
  await page.waitForFunction(() => Number(document.querySelector('#view')?.dataset.zoom) > 1, null, { timeout: 3000 });
  await page.waitForTimeout(300);
  await page.screenshot({ path: join(artifacts, 'view-map-zoom.png') });
  assert.deepEqual(s.errors, []);
  await page.close();
});

test('solo: the HUD, key help, and the guided tutorial advancing', async () => {
  const errors = [];
  const start = await openPage('index.html', errors);
  const href = await start.locator('#tutorial-link a').getAttribute('href');
  assert.match(href, /mode=solo&mission=training&tutorial=on/);
  await start.close();
  // No model loads (forecast off, rules-only advisor): the test is about the tutorial and the HUD.
  const page = await openPage(`index.html${href}&role=medic&speed=40&forecast=off&advisor=rules`, errors);
  // The training mission has no planning stage.
  await page.waitForFunction(() => document.querySelector('#perf')?.dataset.firstFrameMs, null, { timeout: 30000 });
  assert.equal(await page.locator('#tutorial').isVisible(), true);
  assert.equal(await attr(page, '#tutorial', 'data-step'), 'move');
  assert.match(await page.locator('#tutorial-text').textContent(), /^1\/6: Walk forward/);
  assert.equal(await attr(page, '#role-card', 'data-role'), 'medic');
  assert.match(await page.locator('#role-card').textContent(), /^You are the medic: stabilizes victims/);
  assert.match(await page.locator('#evacuated').textContent(), /^A 0\/\d+ · B 0\/\d+ · C 0\/\d+$/);
  assert.match(await page.locator('#status').textContent(), /^(planning|mission) \d+:\d\d/);
  assert.ok(await targetText(page), 'no target line');
  // Key help: H opens the fuller list, H again closes it.
  assert.equal(await page.locator('#keys li.more').first().isVisible(), false);
  await page.keyboard.press('h');
  assert.equal(await attr(page, '#keys', 'data-open'), 'true');
  assert.equal(await page.locator('#keys li.more').first().isVisible(), true);
  await page.keyboard.press('h');
  assert.equal(await attr(page, '#keys', 'data-open'), 'false');
  await phaseIs(page, 'mission');
  // Walk: the first step is done once the cell changes (turn when facing a wall).
  for (let i = 0; i < 12 && (await attr(page, '#tutorial', 'data-step')) === 'move'; i++) {
    await page.keyboard.press(i % 3 === 2 ? 'd' : 'w');
    await page.waitForTimeout(150);
  }
  assert.notEqual(await attr(page, '#tutorial', 'data-step'), 'move', 'walking did not advance the tutorial');
  if ((await attr(page, '#tutorial', 'data-step')) === 'turn') {
    await page.keyboard.press('a');
    await page.waitForFunction(() => document.querySelector('#tutorial')?.dataset.step !== 'turn', null, { timeout: 5000 });
  }
  const step = await attr(page, '#tutorial', 'data-step');
  console.log('tutorial at', step, '-', await page.locator('#tutorial-text').textContent());
  assert.ok(['find-victim', 'role-action'].includes(step), step);
  assert.ok(Number(await attr(page, '#tutorial', 'data-done')) >= 2);
  await page.screenshot({ path: join(artifacts, 'view-tutorial.png') });
  assert.deepEqual(errors, []);
  await page.close();
});
