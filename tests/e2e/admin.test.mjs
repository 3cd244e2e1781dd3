// End-to-end tests of the experimenter console (/admin, static/admin/, docs/admin.md)
// against the real server: `usar serve --study … --admin-token TOKEN` (started by the
// harness), a copy of the tiny test study with a mission long enough to work on.
//
// - Without the token the console shows its login, and its API answers 401.
// - With `#token=` (then gone from the address bar): three participants form a team
//   (two through the study API, who never connect, so AI teammates play their seats;
//   one on the study page); the console lists the session with its players and the
//   study's counts per condition; spectate; pause then resume; a message reaches the
//   participant's page; a Wizard-of-Oz intervention reaches the page's #advisor-log and
//   the console's recent list; a server error lands in the session's result line;
//   remove a participant; download the log; end (the participant gets the interrupted
//   code); download the study's archive (gzip,
//   a tar with manifest.json and the session's log) and its manifest.
// Run: cd tests && node --test e2e/admin.test.mjs
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync, writeFileSync, mkdtempSync, readdirSync, statSync } from 'node:fs';
import { join } from 'node:path';
import { tmpdir } from 'node:os';
import { gunzipSync } from 'node:zlib';
import { ctx, root, artifacts, serverArgs, launchBrowser, openIn, openPage } from './harness.mjs';

const TOKEN = `e2e-console-${process.pid}-0123456789abcdef`;
const STUDY = 'test-admin';
const tiny = readFileSync(join(root, 'studies', 'test-tiny.toml'), 'utf8');
// The tiny study with a mission of 5 minutes (2400 steps at speed 2) and a short wait
// for the team's people to connect.
const study = tiny
  .replace(/^name = .*$/m, `name = "${STUDY}"`)
  .replace(/^mission_steps = \d+$/m, 'mission_steps = 2400')
  .replace(/^join_timeout_s = \d+$/m, 'join_timeout_s = 6');
assert.ok(study.includes(`name = "${STUDY}"`) && study.includes('mission_steps = 2400') && study.includes('join_timeout_s = 6'),
  'studies/test-tiny.toml lacks a name, mission_steps or join_timeout_s line to change');
const studyFile = join(mkdtempSync(join(tmpdir(), 'usar-e2e-admin-')), `${STUDY}.toml`);
writeFileSync(studyFile, study);
serverArgs.push('--study', studyFile, '--admin-token', TOKEN);

const VIEW = { viewport: { width: 720, height: 480 } };
const t0 = Date.now();
const mark = (what) => console.log(`${((Date.now() - t0) / 1000).toFixed(1)} s: ${what}`);

async function api(method, path, { token, body } = {}) {
  const headers = {};
  if (token) headers.Authorization = `Bearer ${token}`;
  if (body !== undefined) headers['Content-Type'] = 'application/json';
  const res = await fetch(ctx.base + path, { method, headers, body: body === undefined ? undefined : JSON.stringify(body) });
  const text = await res.text();
  let json = null;
  try { json = JSON.parse(text); } catch { /* not JSON */ }
  return { status: res.status, json, text };
}

// ---- a participant through the study API (as the study page would post) ----

const PASS = {
  screening: { adult: 'yes' },
  consent: { agree: true },
  check: { webgl2: true, webgpu: false, latency_ms: 12 },
  quiz: { medic: 'The medic' },
};

/** Arrives as `pid` and passes every phase to the lobby; the token. */
async function toLobby(pid) {
  let r = await api('POST', `api/study/${STUDY}/arrive`, { body: { pid, study_id: 'e2e', session_id: `s-${pid}` } });
  assert.equal(r.status, 200, r.text);
  const { token } = r.json;
  for (let i = 0; i < 12; i++) {
    const phase = r.json.phase;
    if (['lobby', 'mission', 'survey', 'done'].includes(phase)) return token;
    r = await api('POST', `api/study/${STUDY}/step`, { body: { token, phase, answers: PASS[phase] ?? {} } });
    assert.equal(r.status, 200, `${pid} at ${phase}: ${r.text}`);
  }
  throw new Error(`${pid} never reached the lobby`);
}

const stateOf = async (token) => (await api('GET', `api/study/${STUDY}/state?token=${token}`)).json;

async function until(what, f, timeout = 30000) {
  const end = Date.now() + timeout;
  for (;;) {
    const v = await f();
    if (v) return v;
    if (Date.now() > end) throw new Error(`timed out: ${what}`);
    await new Promise((r) => setTimeout(r, 250));
  }
}

// ---- a tar read by hand ----

/** The files of an uncompressed tar: name → Buffer (ustar/GNU headers, short names). */
function untar(buf) {
  const files = new Map();
  let off = 0;
  while (off + 512 <= buf.length) {
    const h = buf.subarray(off, off + 512);
    if (h.every((b) => b === 0)) break;
    const str = (a, b) => h.toString('latin1', a, b).replace(/\0.*$/s, '');
    let name = str(0, 100);
    const prefix = str(345, 500);
    // POSIX ustar ("ustar\0") may split a long name into prefix/name; GNU ("ustar  ") does not.
    if (h.toString('latin1', 257, 263) === 'ustar\0' && prefix) name = `${prefix}/${name}`;
    const size = parseInt(str(124, 136).trim() || '0', 8);
    const type = str(156, 157) || '0';
    // The header's checksum: the sum of its bytes with the checksum field as spaces.
    let sum = 0;
    for (let i = 0; i < 512; i++) sum += i >= 148 && i < 156 ? 32 : h[i];
    assert.equal(sum, parseInt(str(148, 156).trim(), 8), `tar header checksum of ${name}`);
    const data = buf.subarray(off + 512, off + 512 + size);
    if (type === '0') files.set(name, Buffer.from(data));
    off += 512 + Math.ceil(size / 512) * 512;
  }
  return files;
}

/** Every file under `dir`. */
function walk(dir) {
  return readdirSync(dir).flatMap((n) => {
    const p = join(dir, n);
    return statSync(p).isDirectory() ? walk(p) : [p];
  });
}

test('without the token the console shows its login and its API answers 401', async () => {
  const errors = [];
  const page = await openPage('admin', errors);
  await page.locator('#admin-login').waitFor({ state: 'visible', timeout: 10000 });
  assert.equal(await page.locator('#admin-main').isVisible(), false);
  assert.equal(await page.locator('#admin-status').getAttribute('data-state'), 'unauthorized');
  // A wrong token: the server's refusal, and the login again.
  await page.locator('#admin-token').fill('not-the-console-token');
  await page.getByRole('button', { name: 'Open' }).click();
  await page.waitForFunction(() => document.querySelector('#admin-status')?.dataset.state === 'unauthorized'
    && /token/.test(document.querySelector('#admin-status').textContent), null, { timeout: 10000 });
  assert.equal(await page.locator('#admin-login').isVisible(), true);
  console.log('wrong token:', await page.locator('#admin-status').textContent());
  assert.equal(await page.evaluate(() => sessionStorage.getItem('usar-admin-token')), null, 'a refused token is kept');
  await page.close();
  // The API itself, without a token and with a wrong one.
  const routes = [
    ['GET', 'api/admin/overview'], ['GET', 'api/admin/sessions'], ['GET', 'api/admin/sessions/x/log'],
    ['POST', 'api/admin/sessions/x/pause'], ['POST', 'api/admin/sessions/x/resume'], ['POST', 'api/admin/sessions/x/end'],
    ['POST', 'api/admin/sessions/x/message'], ['POST', 'api/admin/sessions/x/intervene'], ['POST', 'api/admin/sessions/x/remove'],
    ['GET', `api/admin/studies/${STUDY}/manifest`], ['GET', `api/admin/studies/${STUDY}/archive`],
    ['POST', `api/admin/studies/${STUDY}/remove`],
  ];
  for (const [method, path] of routes) {
    for (const token of [undefined, 'wrong-token-wrong-token']) {
      const r = await api(method, path, { token, body: method === 'POST' ? {} : undefined });
      assert.equal(r.status, 401, `${method} ${path} with ${token ?? 'no token'}: ${r.text}`);
      assert.equal(typeof r.json?.error, 'string');
    }
  }
  assert.equal((await api('GET', 'api/admin/overview', { token: TOKEN })).status, 200);
  // Errors from the 401s of the wrong token are the page's console lines of failed requests only.
  assert.deepEqual(errors.filter((e) => !/401|Unauthorized/.test(e)), []);
});

test('the console lists a live study session and controls it, and downloads its log and the study archive', async (t) => {
  const browser = await launchBrowser();
  t.after(() => browser.close());
  const pageErrors = [];
  const consoleErrors = [];
  const tag = `adm${process.pid}`;

  // The team: Ada on the study page, Bo and Cy through the API (they never connect).
  const ada = { pid: `${tag}ada`, token: await toLobby(`${tag}ada`) };
  const bo = { pid: `${tag}bo`, token: await toLobby(`${tag}bo`) };
  const cy = { pid: `${tag}cy`, token: await toLobby(`${tag}cy`) };
  const s0 = await until('a team forms', async () => {
    const s = await stateOf(ada.token);
    return s.phase === 'mission' && s;
  });
  for (const p of [ada, bo, cy]) p.seat = (await stateOf(p.token)).seat;
  mark(`team ${s0.team}: seats ${ada.seat}, ${bo.seat}, ${cy.seat}`);
  const context = await browser.newContext(VIEW);
  const link = `study/${STUDY}?PROLIFIC_PID=${ada.pid}&STUDY_ID=e2e&SESSION_ID=s-${ada.pid}`;
  const ap = await openIn(context, link, pageErrors);
  await ap.waitForFunction(() => document.body.dataset.phase === 'mission', null, { timeout: 30000 });
  await ap.waitForFunction(() => document.querySelector('#conn')?.dataset.state === 'open', null, { timeout: 30000 });
  await ap.waitForFunction(() => Number(document.querySelector('#status')?.dataset.step) > 0, null, { timeout: 60000 });
  mark('Ada plays');

  // The console, opened with the link usar serve prints.
  const page = await openPage(`admin#token=${TOKEN}`, consoleErrors);
  page.on('dialog', (d) => d.accept());
  const failed = [];
  // The console's own requests (the spectate frame's are the watch view's, tested in hosted.test.mjs).
  page.on('response', (r) => {
    if (r.status() >= 400 && r.frame() === page.mainFrame()) failed.push(`${r.status()} ${r.url()}`);
  });
  await page.locator('#admin-status[data-state=ok]').waitFor({ timeout: 15000 });
  assert.equal(new URL(page.url()).hash, '', 'the token stayed in the address bar');
  assert.equal(await page.evaluate(() => sessionStorage.getItem('usar-admin-token')), TOKEN);
  assert.equal(await page.locator('#admin-login').isVisible(), false);
  // A reload keeps the console open (the token is in sessionStorage).
  await page.reload();
  await page.locator('#admin-status[data-state=ok]').waitFor({ timeout: 15000 });

  // The live session, running, with its players.
  const session = page.locator('.session', { has: page.locator('.team', { hasText: s0.team }) });
  await session.locator('.state[data-state=running]').waitFor({ timeout: 30000 });
  const id = await session.getAttribute('data-session');
  assert.ok(id, 'the session has no id');
  const row = (seat) => session.locator(`.players tbody tr[data-seat="${seat}"]`);
  await until('Ada connected in the console', async () =>
    (await row(ada.seat).getAttribute('data-connected')) === 'true' && (await row(ada.seat).getAttribute('data-human')) === 'true');
  assert.equal(await session.locator('.players tbody tr').count(), 3);
  for (const p of [bo, cy]) {
    assert.equal(await row(p.seat).locator('.kind').textContent(), 'AI', 'an AI plays a seat nobody connected to');
  }
  const adaRow = row(ada.seat);
  assert.equal(await adaRow.locator('td').nth(1).textContent(), s0.role ?? await ap.evaluate(() => document.body.dataset.role));
  // "PSEUDONYM (display name)".
  const pseudonym = (await adaRow.locator('.participant').textContent()).trim().split(' ')[0];
  assert.ok(pseudonym && !pseudonym.includes(ada.pid), `the console shows the participant id, not a pseudonym: ${pseudonym}`);
  // Ping, behind and focus come from the page's reports (ClientMsg::Report, after every pong).
  await until('Ada\'s page reports its round trip', async () => /^\d+ ms$/.test(await adaRow.locator('.rtt').textContent()), 20000);
  assert.match(await adaRow.locator('.behind').textContent(), /^\d+$/);
  assert.match(await adaRow.locator('.focus').textContent(), /^\d+/);
  console.log('Ada in the console:', (await adaRow.innerText()).replace(/\s+/g, ' '));
  assert.match(await session.locator('.study').textContent(), /condition advisor\b.*, advisor rules$/);
  assert.match(await session.locator('.clock').textContent(), /^step \d+ \(\d+:\d\d of mission time/);
  // The study: counts per condition and its session.
  const st = page.locator(`.study[data-study="${STUDY}"]`);
  const cond = st.locator('.counts tr[data-condition=advisor]');
  assert.equal(await cond.locator('[data-count=arrived]').textContent(), '3');
  assert.equal(await cond.locator('[data-count=mission]').textContent(), '3');
  assert.equal(await st.locator('.counts tr[data-condition=none] [data-count=arrived]').textContent(), '0');
  await st.locator(`.study-sessions tr[data-session="${id}"]`).waitFor();
  await page.screenshot({ path: join(artifacts, 'admin-console.png'), fullPage: true });

  // Spectate: the watch view in the console, and the link for a new tab.
  const watch = await session.locator('a.watch').getAttribute('href');
  assert.equal(watch, `/index.html?mode=watch&session=${id}`);
  assert.equal(await session.locator('a.watch').getAttribute('target'), '_blank');
  await session.locator('.spectate-here').click();
  await page.locator('#spectate').waitFor({ state: 'visible' });
  const frame = page.frameLocator('#spectate-frame');
  await frame.locator('#status[data-step]').waitFor({ state: 'attached', timeout: 60000 });
  await until('the watch view follows the session', async () =>
    Number(await frame.locator('#status').getAttribute('data-step')) > 0, 60000);
  mark('spectating');
  await page.locator('#spectate-close').click();
  assert.equal(await page.locator('#spectate').isVisible(), false);

  // Pause, then resume.
  const result = session.locator('.result');
  await session.locator('button.pause').click();
  await session.locator('.state[data-state=paused]').waitFor({ timeout: 10000 });
  assert.equal(await result.textContent(), 'paused');
  assert.equal(await session.locator('button.pause').textContent(), 'Resume');
  const stepOf = async () => Number(await session.locator('.clock').getAttribute('data-step'));
  const pausedAt = await stepOf();
  await page.waitForTimeout(1500);
  assert.equal(await stepOf(), pausedAt, 'the mission ran on while paused');
  await session.locator('button.pause').click();
  await session.locator('.state[data-state=running]').waitFor({ timeout: 10000 });
  assert.equal(await result.textContent(), 'resumed');
  await until('the mission runs again', async () => (await stepOf()) > pausedAt + 4);
  mark('paused and resumed');

  // A message to Ada's seat reaches her page's chat.
  await session.locator('form.message select.to').selectOption(String(ada.seat));
  await session.locator('form.message input.text').fill('Ada, please check your connection');
  await session.locator('form.message button').click();
  await until('the message is sent', async () => /message sent/.test(await result.textContent()));
  await ap.locator('#chat-log li', { hasText: 'Ada, please check your connection' }).waitFor({ timeout: 15000 });
  // A Wizard-of-Oz intervention to Ada: her advisor panel and the console's recent list.
  const woz = 'A critical victim waits in the west wing.';
  await session.locator(`form.intervene input[type=checkbox][data-seat="${ada.seat}"]`).check();
  await session.locator('form.intervene input.text').fill(woz);
  await session.locator('form.intervene button').click();
  await until('the intervention is sent', async () => /intervention sent/.test(await result.textContent()));
  await ap.locator('#advisor-log li', { hasText: woz }).waitFor({ timeout: 15000 });
  assert.equal(await ap.locator('#advisor-log li', { hasText: woz }).getAttribute('data-type'), 'wizard_of_oz');
  const recent = session.locator('.recent li[data-by-hand=true][data-type=wizard_of_oz]', { hasText: woz });
  await recent.waitFor({ timeout: 10000 });
  console.log('recent:', await recent.textContent());
  assert.ok(Number(await session.locator('.by-hand').textContent()) >= 4, 'pause, resume, message, intervention by hand');
  // The server's refusal, in the session's result line.
  await session.locator(`form.intervene input[type=checkbox][data-seat="${ada.seat}"]`).check();
  await session.locator('form.intervene input.kind').fill('pause');
  await session.locator('form.intervene input.text').fill('not a real intervention');
  await session.locator('form.intervene button').click();
  await page.waitForFunction((sid) => {
    const r = document.querySelector(`.session[data-session="${sid}"] .result`);
    return r?.dataset.ok === 'false' && /not pause or resume/.test(r.textContent);
  }, id, { timeout: 10000 });
  console.log('refused:', await result.textContent());
  await session.locator('form.intervene input.kind').fill('wizard_of_oz');
  mark('message and intervention');

  // Remove Bo: his outcome is "removed", an AI keeps his seat.
  await row(bo.seat).locator('button.remove').click();
  await until('Bo is removed', async () => /removed/.test(await result.textContent()));
  console.log('remove:', await result.textContent());
  const boState = await until('Bo is done', async () => {
    const s = await stateOf(bo.token);
    return s.phase === 'done' && s;
  });
  assert.equal(boState.code, 'TINY-REMOVED');
  await until('the console shows Bo gone', async () => (await row(bo.seat).locator('.conn').textContent()) === 'gone');
  await until('the study counts the removal', async () =>
    /removed 1/.test(await st.locator('.counts tr[data-condition=advisor]').textContent()));

  // The session's log, downloaded with the token.
  const [logDl] = await Promise.all([page.waitForEvent('download'), session.locator('button.log').click()]);
  assert.equal(logDl.suggestedFilename(), `${id}.jsonl`);
  const lines = readFileSync(await logDl.path(), 'utf8').trim().split('\n').map((l) => JSON.parse(l));
  assert.equal(lines[0].msg.sub_type, 'start', 'the log starts with its trial start');
  const byHand = lines.filter((l) => l.data?.advisor === 'experimenter').map((l) => l.data.type);
  console.log(`log: ${lines.length} lines; by hand: ${byHand}`);
  assert.ok(byHand.includes('wizard_of_oz') && byHand.includes('pause') && byHand.includes('resume'), `${byHand}`);

  // End: the session stops; Ada's part ends with the "interrupted" outcome and its code.
  await session.locator('button.end').click();
  await session.locator('.state[data-state=ended]').waitFor({ timeout: 15000 });
  assert.equal(await session.locator('button.end').isDisabled(), true);
  const adaState = await until('Ada is done', async () => {
    const s = await stateOf(ada.token);
    return s.phase === 'done' && s;
  });
  assert.equal(adaState.code, 'TINY-INTERRUPTED');
  await ap.waitForFunction(() => document.body.dataset.phase === 'done', null, { timeout: 60000 });
  mark('ended; Ada has the interrupted code');

  // The study's archive: gzip, a tar with the manifest and the session's log.
  const [arDl] = await Promise.all([page.waitForEvent('download'), st.locator('button.archive').click()]);
  assert.equal(arDl.suggestedFilename(), `${STUDY}.tar.gz`);
  const gz = readFileSync(await arDl.path());
  assert.deepEqual([gz[0], gz[1]], [0x1f, 0x8b], 'not gzip');
  const files = untar(gunzipSync(gz));
  console.log('archive:', [...files.keys()].join(', '));
  assert.ok(files.has('manifest.json'), 'no manifest.json in the archive');
  const manifest = JSON.parse(files.get('manifest.json').toString('utf8'));
  assert.equal(manifest.format, 'usar-study-archive/1');
  assert.equal(manifest.study, STUDY);
  assert.ok(manifest.sessions.includes(id));
  const rows = manifest.rows.filter((r) => r.session === id);
  assert.equal(rows.length, 3, JSON.stringify(manifest.rows));
  for (const r of rows) {
    assert.equal(r.condition, 'advisor');
    assert.equal(r.log_file, `sessions/${id}.jsonl`);
    assert.equal(r.log_path, undefined, 'a server path in the manifest');
  }
  assert.equal(rows.find((r) => r.seat === bo.seat).outcome, 'removed');
  assert.equal(rows.find((r) => r.seat === ada.seat).pseudonym, pseudonym);
  assert.ok(files.has(`sessions/${id}.jsonl`), 'the session log is not in the archive');
  const archived = files.get(`sessions/${id}.jsonl`).toString('utf8').trim().split('\n');
  assert.ok(archived.length >= lines.length, 'the archived log is shorter than the one downloaded before');
  // And the manifest by itself.
  const [mDl] = await Promise.all([page.waitForEvent('download'), st.locator('button.manifest').click()]);
  const m2 = JSON.parse(readFileSync(await mDl.path(), 'utf8'));
  assert.equal(m2.format, 'usar-study-archive/1');
  assert.deepEqual(m2.rows.map((r) => r.pseudonym).sort(), manifest.rows.map((r) => r.pseudonym).sort());
  await page.screenshot({ path: join(artifacts, 'admin-console-ended.png'), fullPage: true });

  // The token is nowhere in the server's data.
  for (const f of walk(ctx.data)) {
    assert.ok(!readFileSync(f).includes(TOKEN), `the console token is in ${f}`);
  }
  assert.deepEqual(pageErrors, []);
  // The only failed request of the console is the intervention it was meant to have refused.
  console.log('failed requests:', failed);
  assert.deepEqual(failed.filter((f) => !f.startsWith('400 ') || !f.endsWith(`/api/admin/sessions/${id}/intervene`)), []);
  console.log('console errors (the spectate frame\'s included):', consoleErrors);
});
