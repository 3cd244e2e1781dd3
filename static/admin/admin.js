// The experimenter's console (/admin, docs/admin.md): the studies with their
// counts per condition and their sessions, every live session with its
// players, and the controls (spectate, pause/resume, end, message a seat,
// an intervention by hand, remove a participant, download logs and study
// archives).
//
// The token: `usar serve` prints the console's link with the token in the
// URL fragment (`/admin#token=…`), which browsers never send. The page takes
// it from there, removes it from the address bar (and so from the history)
// and keeps it in sessionStorage for this tab only; without one it asks for
// it. Every API call sends it as `Authorization: Bearer TOKEN`; it is never
// put in a URL. A 401 forgets it and asks again.
//
// The page polls GET /api/admin/overview about once a second and updates its
// elements in place (a form being typed into keeps its text). Everything the
// server sends is shown with textContent, never as HTML.
//
// No framework and no build step: one ES module.

const KEY = 'usar-admin-token';
const POLL_MS = 1000;
const $ = (id) => document.getElementById(id);

const ui = {
  status: $('admin-status'),
  server: $('admin-server'),
  login: $('admin-login'),
  tokenInput: $('admin-token'),
  main: $('admin-main'),
  noStudies: $('no-studies'),
  studyList: $('study-list'),
  noSessions: $('no-sessions'),
  sessionList: $('session-list'),
  sessionCount: $('session-count'),
  spectate: $('spectate'),
  spectateId: $('spectate-id'),
  spectateFrame: $('spectate-frame'),
  spectateClose: $('spectate-close'),
  template: $('session-template'),
};

// ---- the token ----

const store = {
  get() { try { return sessionStorage.getItem(KEY) || ''; } catch { return memoryToken; } },
  set(t) { memoryToken = t; try { sessionStorage.setItem(KEY, t); } catch { /* private mode: kept in memory */ } },
  clear() { memoryToken = ''; try { sessionStorage.removeItem(KEY); } catch { /* nothing */ } },
};
let memoryToken = '';

/** The token of the URL fragment (`#token=…`), removed from the address bar. */
function tokenFromFragment() {
  const frag = new URLSearchParams(location.hash.replace(/^#/, ''));
  const t = (frag.get('token') ?? '').trim();
  if (location.hash) history.replaceState(null, '', location.pathname + location.search);
  return t;
}

function setStatus(state, text) {
  ui.status.dataset.state = state;
  ui.status.textContent = text;
}

function showLogin(why) {
  stopPolling();
  ui.main.hidden = true;
  ui.login.hidden = false;
  setStatus('unauthorized', why);
  ui.tokenInput.focus();
}

ui.login.addEventListener('submit', (e) => {
  e.preventDefault();
  const t = ui.tokenInput.value.trim();
  if (!t) {
    setStatus('unauthorized', 'type the token first');
    return;
  }
  store.set(t);
  ui.tokenInput.value = '';
  ui.login.hidden = true;
  startPolling();
});

// ---- the API ----

class ApiError extends Error {
  constructor(status, message) {
    super(message);
    this.status = status;
  }
}

/** The server's `error` of a failed answer, else its HTTP status. */
async function errorOf(res) {
  let text = '';
  try { text = await res.text(); } catch { /* no body */ }
  try {
    const v = JSON.parse(text);
    if (v && typeof v.error === 'string') return v.error;
  } catch { /* not JSON */ }
  return `HTTP ${res.status}${text ? `: ${text.slice(0, 200)}` : ''}`;
}

/** A console call with the token; the response, or an ApiError (a 401 also shows the login). */
async function call(method, path, body) {
  const headers = { Authorization: `Bearer ${store.get()}` };
  const init = { method, headers, cache: 'no-store', referrerPolicy: 'no-referrer' };
  if (body !== undefined) {
    headers['Content-Type'] = 'application/json';
    init.body = JSON.stringify(body);
  }
  let res;
  try {
    res = await fetch(path, init);
  } catch (e) {
    throw new ApiError(0, `the server did not answer (${e.message})`);
  }
  if (res.ok) return res;
  const why = await errorOf(res);
  if (res.status === 401) {
    store.clear();
    showLogin(`not allowed: ${why}`);
  }
  throw new ApiError(res.status, why);
}

const getJson = async (path) => (await call('GET', path)).json();
const postJson = async (path, body = {}) => (await call('POST', path, body)).json();

/** GETs `path` with the token and saves the answer as a file (the server's name, else `fallback`). */
async function download(path, fallback) {
  const res = await call('GET', path);
  const disposition = res.headers.get('Content-Disposition') ?? '';
  const name = disposition.match(/filename="([^"]+)"/)?.[1] ?? fallback;
  const blob = await res.blob();
  const url = URL.createObjectURL(blob);
  const a = document.createElement('a');
  a.href = url;
  a.download = name;
  a.hidden = true;
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 60000);
  return { name, bytes: blob.size };
}

const enc = encodeURIComponent;
const sessionPath = (id, what) => `/api/admin/sessions/${enc(id)}/${what}`;
const studyPath = (name, what) => `/api/admin/studies/${enc(name)}/${what}`;

// ---- polling ----

let timer = null;
let polling = false;
let last = null;

function startPolling() {
  polling = true;
  ui.main.hidden = false;
  ui.login.hidden = true;
  setStatus('starting', 'connecting…');
  poll();
}

function stopPolling() {
  polling = false;
  clearTimeout(timer);
  timer = null;
}

/** Fetches the overview now (and then again about a second after each answer). */
async function poll() {
  clearTimeout(timer);
  timer = null;
  if (!polling) return;
  try {
    const o = await getJson('/api/admin/overview');
    last = o;
    render(o);
    setStatus('ok', `updated ${new Date().toLocaleTimeString()}`);
  } catch (e) {
    if (e.status === 401) return;
    setStatus('error', e.message);
  }
  if (polling) timer = setTimeout(poll, POLL_MS);
}

// ---- rendering helpers ----

/** An element `tag` with text `text` and attributes `attrs`. */
function el(tag, text, attrs = {}) {
  const e = document.createElement(tag);
  if (text !== undefined && text !== null) e.textContent = String(text);
  for (const [k, v] of Object.entries(attrs)) {
    if (v !== undefined && v !== null) e.setAttribute(k, String(v));
  }
  return e;
}

function button(text, cls, onClick) {
  const b = el('button', text, { type: 'button', class: cls });
  b.addEventListener('click', onClick);
  return b;
}

/** Fills `container` with `build()` only when `key` differs from the last time (so an
 * element a person is about to click is not replaced by an identical one). */
const built = new WeakMap();
function fill(container, key, build) {
  if (built.get(container) === key) return;
  built.set(container, key);
  container.replaceChildren(...build());
}

const setText = (node, text) => {
  const t = String(text ?? '');
  if (node.textContent !== t) node.textContent = t;
};

/** m:ss of a count of seconds. */
function clock(seconds) {
  const s = Math.max(0, Math.floor(seconds));
  return `${Math.floor(s / 60)}:${String(s % 60).padStart(2, '0')}`;
}

/** The state a session is in, for people: lobby, running, paused or ended. */
const stateOf = (s) => (s.state === 'running' && s.paused ? 'paused' : s.state);

/** Shows the outcome of an action on `line` (`ok` false: in the error colour). */
function result(line, ok, text) {
  line.dataset.ok = String(ok);
  line.textContent = text;
}

/**
 * Runs `action` (an async function answering a text) for the result line `line`,
 * with `buttons` disabled meanwhile; then polls at once.
 */
async function run(line, buttons, action) {
  for (const b of buttons) b.disabled = true;
  result(line, true, '…');
  try {
    result(line, true, await action());
  } catch (e) {
    result(line, false, e.message);
  } finally {
    for (const b of buttons) b.disabled = false;
    poll();
  }
}

// ---- studies ----

const COUNTS = [
  ['arrived', 'arrived'],
  ['lobby', 'in lobby'],
  ['mission', 'in mission'],
  ['completed', 'completed'],
  ['dropped', 'dropped'],
];

/** The study's element, made once and updated on every poll. */
const studyViews = new Map();

function studyView(name) {
  let v = studyViews.get(name);
  if (v) return v;
  const root = el('article', null, { class: 'study', 'data-study': name });
  const head = el('header');
  const title = el('b', name, { class: 'title' });
  const sub = el('span', '', { class: 'quiet totals' });
  head.append(title, ' ', sub);
  const counts = el('table', null, { class: 'counts' });
  const thead = el('thead');
  const hr = el('tr');
  hr.append(el('th', 'condition'), el('th', 'advisor'), el('th', 'teammates'), el('th', 'teams'));
  for (const [, label] of COUNTS) hr.append(el('th', label));
  hr.append(el('th', 'other outcomes'));
  thead.append(hr);
  const cbody = el('tbody');
  counts.append(thead, cbody);
  const line = el('p', '', { class: 'result quiet', 'aria-live': 'polite' });
  const controls = el('div', null, { class: 'controls' });
  const archive = button('Download archive (.tar.gz)', 'archive', () =>
    run(line, [archive], async () => {
      const d = await download(studyPath(name, 'archive'), `${name}.tar.gz`);
      return `saved ${d.name} (${d.bytes} bytes)`;
    }));
  const manifest = button('Download manifest', 'manifest', () =>
    run(line, [manifest], async () => {
      const d = await download(studyPath(name, 'manifest'), `${name}-manifest.json`);
      return `saved ${d.name} (${d.bytes} bytes)`;
    }));
  controls.append(archive, manifest);
  // A participant removed by pseudonym (one in the lobby, say, who has no seat yet).
  const removeForm = el('form', null, { class: 'remove-participant' });
  const pseudo = el('input', null, { class: 'pseudonym', placeholder: 'participant pseudonym', size: 24 });
  const removeBtn = el('button', 'Remove participant', { type: 'submit' });
  removeForm.append(pseudo, removeBtn);
  removeForm.addEventListener('submit', (e) => {
    e.preventDefault();
    const p = pseudo.value.trim();
    if (!p) {
      result(line, false, 'type the pseudonym of the participant to remove');
      return;
    }
    if (!confirm(`Remove participant ${p} from study ${name}? They get the "removed" code; an AI plays their seat.`)) return;
    run(line, [removeBtn], async () => {
      const r = await postJson(studyPath(name, 'remove'), { pseudonym: p });
      pseudo.value = '';
      return removedText(r.removed);
    });
  });
  const sessions = el('table', null, { class: 'study-sessions' });
  const sh = el('tr');
  for (const h of ['session', 'team', 'condition', 'mission', 'state', 'participants', '']) sh.append(el('th', h));
  const shead = el('thead');
  shead.append(sh);
  const sbody = el('tbody');
  sessions.append(shead, sbody);
  const none = el('p', 'No team has formed yet.', { class: 'quiet no-sessions' });
  root.append(head, counts, controls, removeForm, el('h3', 'Sessions', { class: 'quiet' }), none, sessions, line);
  ui.studyList.append(root);
  v = { root, title, sub, cbody, sbody, none, sessions, line, logButtons: new Map() };
  studyViews.set(name, v);
  return v;
}

function removedText(r) {
  if (!r) return 'removed';
  const code = r.code ? `, code ${r.code}` : '';
  const where = r.session ? `; an AI plays their seat in ${r.session}` : '';
  return `removed ${r.pseudonym} (outcome ${r.outcome}${code})${where}`;
}

function countRow(label, c) {
  const tr = el('tr');
  tr.append(el('td', label), el('td', c.advisor ?? ''), el('td', c.teammates ?? ''), el('td', c.teams ?? ''));
  for (const [k] of COUNTS) tr.append(el('td', c[k] ?? 0, { 'data-count': k }));
  const others = Object.entries(c.outcomes ?? {})
    .filter(([o]) => !['completed', 'dropped', 'teammate_dropped'].includes(o))
    .map(([o, n]) => `${o} ${n}`)
    .join(', ');
  tr.append(el('td', others, { class: 'quiet' }));
  return tr;
}

function renderStudy(st) {
  const v = studyView(st.study);
  setText(v.title, st.title ? `${st.title} (${st.study})` : st.study);
  setText(v.sub, `${st.arrived} arrived, ${st.before_lobby} before the lobby, ${st.survey} in the survey, ${st.teams} team(s)`);
  const rows = [];
  const all = countRow('all', { ...st, advisor: '', teammates: '' });
  all.dataset.condition = '';
  all.classList.add('total');
  rows.push(all);
  for (const c of st.conditions ?? []) {
    const tr = countRow(c.condition, c);
    tr.dataset.condition = c.condition;
    rows.push(tr);
  }
  fill(v.cbody, JSON.stringify(rows.map((r) => r.outerHTML)), () => rows);
  const sessions = st.sessions ?? [];
  v.none.hidden = sessions.length > 0;
  v.sessions.hidden = sessions.length === 0;
  fill(v.sbody, JSON.stringify(sessions), () => sessions.map((s) => {
    const tr = el('tr', null, { 'data-session': s.session, 'data-state': s.state });
    const seats = (s.seats ?? []).map((p, i) => `${i}: ${p ?? 'AI'}`).join(', ');
    const of = s.of > 1 ? ` (${s.index + 1} of ${s.of})` : '';
    tr.append(el('td', s.session), el('td', s.code ?? s.team), el('td', s.condition),
      el('td', `${s.mission}${of}`), el('td', s.live ? `${s.state}, live` : s.state), el('td', seats));
    const td = el('td');
    // Buttons are kept across polls (a click must not land on a replaced element).
    let b = v.logButtons.get(s.session);
    if (!b) {
      b = button('Download log', 'log', () =>
        run(v.line, [b], async () => {
          const d = await download(sessionPath(s.session, 'log'), `${s.session}.jsonl`);
          return `saved ${d.name} (${d.bytes} bytes)`;
        }));
      v.logButtons.set(s.session, b);
    }
    td.append(b);
    tr.append(td);
    return tr;
  }));
}

function renderStudies(studies) {
  ui.noStudies.hidden = studies.length > 0;
  const seen = new Set();
  for (const st of studies) {
    seen.add(st.study);
    renderStudy(st);
  }
  for (const [name, v] of studyViews) {
    if (!seen.has(name)) {
      v.root.remove();
      studyViews.delete(name);
    }
  }
}

// ---- live sessions ----

/** Each live session's element, made once from the template and updated on every poll. */
const sessionViews = new Map();

function sessionView(id) {
  let v = sessionViews.get(id);
  if (v) return v;
  const root = ui.template.content.firstElementChild.cloneNode(true);
  root.dataset.session = id;
  const q = (sel) => root.querySelector(sel);
  v = {
    id,
    root,
    team: q('.team'),
    mission: q('.mission'),
    state: q('.state'),
    clock: q('.clock'),
    lag: q('.lag'),
    study: q('.study'),
    players: q('.players tbody'),
    watch: q('.watch'),
    spectateHere: q('.spectate-here'),
    pause: q('.pause'),
    end: q('.end'),
    log: q('.log'),
    messageForm: q('form.message'),
    to: q('form.message .to'),
    messageText: q('form.message .text'),
    messageSend: q('form.message button'),
    interveneForm: q('form.intervene'),
    receivers: q('form.intervene .receivers'),
    kind: q('form.intervene .kind'),
    interveneText: q('form.intervene .text'),
    interveneSend: q('form.intervene button'),
    advice: q('details.advice'),
    delivered: q('.delivered'),
    withheld: q('.withheld'),
    byHand: q('.by-hand'),
    recent: q('.recent'),
    result: q('.result'),
    removeButtons: [],
    seatsKey: '',
    data: null,
  };
  v.advice.open = true;
  wireSession(v);
  sessionViews.set(id, v);
  ui.sessionList.append(root);
  return v;
}

/** Who sits in `p`'s seat, for people. */
function who(p) {
  if (p.pid && p.name && p.name !== p.pid) return `${p.pid} (${p.name})`;
  return p.pid ?? p.name ?? '';
}

function wireSession(v) {
  const { id } = v;
  v.spectateHere.addEventListener('click', () => {
    const s = v.data;
    if (!s) return;
    ui.spectate.hidden = false;
    ui.spectateId.textContent = `${s.team} (${id})`;
    ui.spectateFrame.dataset.session = id;
    if (ui.spectateFrame.getAttribute('src') !== s.watch) ui.spectateFrame.src = s.watch;
    ui.spectate.scrollIntoView({ block: 'nearest' });
  });
  v.pause.addEventListener('click', () => {
    const paused = v.data?.paused;
    run(v.result, [v.pause], async () => {
      const r = await postJson(sessionPath(id, paused ? 'resume' : 'pause'));
      return r.done ?? (paused ? 'resumed' : 'paused');
    });
  });
  v.end.addEventListener('click', () => {
    const s = v.data;
    if (!confirm(`End the mission of team ${s?.team ?? id} now? It cannot be restarted.`)) return;
    run(v.result, [v.end], async () => (await postJson(sessionPath(id, 'end'))).done ?? 'ended');
  });
  v.log.addEventListener('click', () =>
    run(v.result, [v.log], async () => {
      const d = await download(sessionPath(id, 'log'), `${id}.jsonl`);
      return `saved ${d.name} (${d.bytes} bytes)`;
    }));
  v.messageForm.addEventListener('submit', (e) => {
    e.preventDefault();
    const text = v.messageText.value.trim();
    if (v.to.value === '') {
      result(v.result, false, 'choose the seat to send the message to');
      return;
    }
    if (!text) {
      result(v.result, false, 'type the message first');
      return;
    }
    const seat = Number(v.to.value);
    run(v.result, [v.messageSend], async () => {
      const r = await postJson(sessionPath(id, 'message'), { seat, text });
      v.messageText.value = '';
      return r.done ?? `message sent to seat ${seat}`;
    });
  });
  v.interveneForm.addEventListener('submit', (e) => {
    e.preventDefault();
    const seats = [...v.receivers.querySelectorAll('input[type=checkbox]:checked')].map((c) => Number(c.value));
    const text = v.interveneText.value.trim();
    const kind = v.kind.value.trim() || 'wizard_of_oz';
    if (seats.length === 0) {
      result(v.result, false, 'tick at least one receiver');
      return;
    }
    if (!text) {
      result(v.result, false, 'type what the advisor says first');
      return;
    }
    if (!/^[a-z0-9_]{1,40}$/.test(kind)) {
      result(v.result, false, 'the type is 1 to 40 lower-case letters, digits or _');
      return;
    }
    run(v.result, [v.interveneSend], async () => {
      const r = await postJson(sessionPath(id, 'intervene'), { seats, text, kind });
      v.interveneText.value = '';
      return r.done ?? `intervention sent to ${seats.length} seat(s)`;
    });
  });
}

/** Removes the person in `p`'s seat of session `s` (after a confirmation). */
function removeSeat(v, p) {
  const s = v.data;
  const pseudonym = p.pid ?? s?.study?.seats?.[p.seat] ?? null;
  if (!confirm(`Remove ${pseudonym ?? 'the person'} (seat ${p.seat}, ${p.role}) from team ${s?.team ?? v.id}? An AI plays the seat for the rest of the mission.`)) return;
  run(v.result, v.removeButtons, async () => {
    // A study's reserved seat whose participant never connected has no player id
    // in the session; the study removes them by pseudonym.
    const r = !p.pid && pseudonym && s?.study?.study
      ? await postJson(studyPath(s.study.study, 'remove'), { pseudonym })
      : await postJson(sessionPath(v.id, 'remove'), { seat: p.seat });
    return r.removed ? removedText(r.removed) : (r.done ?? `removed the person in seat ${p.seat}`);
  });
}

function connectionText(p) {
  if (p.gone) return 'gone';
  if (p.connected) return p.queued > 0 ? `connected (${p.queued} queued)` : 'connected';
  return p.pid ? 'away' : '—';
}

function renderPlayers(v, s) {
  const players = s.players ?? [];
  const studySeats = s.study?.seats ?? [];
  fill(v.players, JSON.stringify([s.state, players, studySeats]), () => playerRows(v, s, players, studySeats));
  seatChoices(v, players);
}

function playerRows(v, s, players, studySeats) {
  v.removeButtons = [];
  return players.map((p) => {
    const tr = el('tr', null, {
      'data-seat': p.seat,
      'data-role': p.role,
      'data-human': p.human,
      'data-connected': p.connected,
      'data-hidden': p.hidden,
    });
    const participant = who(p) || studySeats[p.seat] || '';
    tr.append(
      el('td', p.seat),
      el('td', p.role),
      el('td', participant, { class: 'participant' }),
      el('td', p.human ? 'human' : 'AI', { class: 'kind' }),
      el('td', connectionText(p), { class: 'conn' }),
      el('td', p.rtt_ms == null ? '' : `${p.rtt_ms} ms`, { class: 'rtt' }),
      el('td', p.behind == null ? '' : p.behind, { class: 'behind' }),
      el('td', `${p.focus_losses}${p.hidden ? ' (hidden now)' : ''}`, { class: 'focus' }),
    );
    const td = el('td');
    const removable = s.state !== 'ended' && !p.gone && (p.pid || studySeats[p.seat]);
    if (removable) {
      const b = button('Remove', 'remove', () => removeSeat(v, p));
      b.dataset.seat = p.seat;
      v.removeButtons.push(b);
      td.append(b);
    }
    tr.append(td);
    return tr;
  });
}

/** The seat choices of the message and intervention forms (a choice being made stays). */
function seatChoices(v, players) {
  const key = players.map((p) => `${p.seat}:${p.role}:${who(p)}`).join('|');
  if (key !== v.seatsKey) {
    v.seatsKey = key;
    const chosen = v.to.value;
    const ticked = new Set([...v.receivers.querySelectorAll('input:checked')].map((c) => c.value));
    v.to.replaceChildren(el('option', 'choose a seat', { value: '' }));
    v.receivers.replaceChildren();
    for (const p of players) {
      const label = `${p.seat} ${p.role}${who(p) ? ` (${who(p)})` : ''}`;
      v.to.append(el('option', label, { value: p.seat }));
      const box = el('input', null, { type: 'checkbox', value: p.seat, 'data-seat': p.seat });
      box.checked = ticked.has(String(p.seat));
      const l = el('label');
      l.append(box, ` ${p.seat} ${p.role}`);
      v.receivers.append(l, ' ');
    }
    if ([...v.to.options].some((o) => o.value === chosen)) v.to.value = chosen;
  }
}

function renderRecent(v, s) {
  const recent = s.recent ?? [];
  fill(v.recent, JSON.stringify(recent), () => recent.slice().reverse().map((i) => {
    const to = (i.receivers ?? []).join(', ');
    const held = i.withheld ? ` — held back: ${i.withheld}` : '';
    const li = el('li', `[${i.mission_timer}] ${i.advisor} → ${to}: ${i.content} (${i.type})${held}`, {
      'data-type': i.type,
      'data-withheld': Boolean(i.withheld),
      'data-by-hand': i.advisor === 'experimenter',
      title: i.explanation ?? '',
    });
    return li;
  }));
}

function renderSession(s) {
  const v = sessionView(s.session);
  v.data = s;
  const state = stateOf(s);
  v.root.dataset.state = state;
  setText(v.team, s.team);
  setText(v.mission, s.mission);
  setText(v.state, state);
  v.state.dataset.state = state;
  const speed = s.speed > 1 ? ` at ${s.speed}×` : '';
  setText(v.clock, `step ${s.step} (${clock(s.step / 4)} of mission time${speed}), score ${s.score}`);
  v.clock.dataset.step = s.step;
  setText(v.lag, `tick lag ${s.tick_lag_ms} ms`);
  v.lag.dataset.ms = s.tick_lag_ms;
  const st = s.study;
  const advisor = s.advisor ? `, advisor ${s.advisor}` : '';
  setText(v.study, (st ? `study ${st.study}, condition ${st.condition}, mission ${st.index + 1} of ${st.of}` : `${s.people} people, ${s.connected} connected`) + advisor);
  if (v.watch.getAttribute('href') !== s.watch) v.watch.href = s.watch;
  v.pause.textContent = s.paused ? 'Resume' : 'Pause';
  v.pause.disabled = s.state !== 'running';
  v.end.disabled = s.state === 'ended';
  const over = s.state === 'ended';
  v.messageSend.disabled = over;
  v.interveneSend.disabled = over;
  renderPlayers(v, s);
  setText(v.delivered, s.delivered);
  setText(v.withheld, s.withheld);
  setText(v.byHand, s.by_hand);
  renderRecent(v, s);
}

function renderSessions(sessions) {
  ui.noSessions.hidden = sessions.length > 0;
  setText(ui.sessionCount, sessions.length ? `(${sessions.length})` : '');
  const seen = new Set();
  for (const s of sessions) {
    seen.add(s.session);
    renderSession(s);
  }
  for (const [id, v] of sessionViews) {
    if (!seen.has(id)) {
      v.root.remove();
      sessionViews.delete(id);
      if (ui.spectateFrame.dataset.session === id) closeSpectate();
    }
  }
}

function closeSpectate() {
  ui.spectate.hidden = true;
  ui.spectateFrame.src = 'about:blank';
  delete ui.spectateFrame.dataset.session;
}
ui.spectateClose.addEventListener('click', closeSpectate);

function render(o) {
  const srv = o.server ?? {};
  const parts = [];
  if (srv.instance) parts.push(`instance ${srv.instance}`);
  parts.push(`${srv.live_sessions ?? 0} live session(s)${srv.max_sessions ? ` of ${srv.max_sessions}` : ''}`);
  parts.push(`${srv.connections ?? 0} connection(s)`);
  if (srv.advisor) parts.push(`advisor ${srv.advisor}`);
  setText(ui.server, parts.join(' · '));
  renderStudies(o.studies ?? []);
  renderSessions(o.sessions ?? []);
}

// ---- start ----

const fromFragment = tokenFromFragment();
if (fromFragment) store.set(fromFragment);
if (store.get()) {
  startPolling();
} else {
  showLogin('no token: open the link usar serve printed, or type the token');
}

// For tests and the browser's console: the last overview received.
globalThis.usarAdmin = { get overview() { return last; }, poll };
