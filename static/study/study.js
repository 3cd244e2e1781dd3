// The participant's side of a study: one page, /study/NAME?PROLIFIC_PID=…,
// that shows whatever phase the study's server says the participant is in
// (docs/studies.md), from the screening questions to the completion code.
//
// The server holds the state; this page only draws it and posts each step.
// So a reload, a closed tab or a lost connection loses nothing: the
// participant's token is kept in localStorage (per study), a page without it
// arrives again with the participant id of the link (which the server
// recognises), every request that fails on the network or with a 5xx is
// retried with a growing wait (said on screen), and answers typed into a
// form are kept as a draft until the server has taken them.
//
// No framework and no build step: an ES module on the mission's JavaScript
// API (static/usar.js, docs/embedding.md), which mounts the practice (solo,
// AI teammates) and the team mission (hosted play, with the seat's resume
// token from the server).
import { load, Mission, resolveConfig } from '../usar.js';

const q = new URLSearchParams(location.search);
// /study/NAME (the server's route); ?study=NAME for the page opened as a file of static/.
const study = decodeURIComponent(location.pathname.match(/\/study\/([^/]+)\/?$/)?.[1] ?? q.get('study') ?? '');
const link = {
  pid: (q.get('PROLIFIC_PID') ?? '').trim(),
  study_id: (q.get('STUDY_ID') ?? '').trim(),
  session_id: (q.get('SESSION_ID') ?? '').trim(),
};
const api = (path) => `/api/study/${encodeURIComponent(study)}/${path}`;
const KEY = `usar-study-${study}`;
const $ = (id) => document.getElementById(id);
const root = $('study');

/** The participant's saved token (and the participant id it was issued for). */
const saved = {
  get() { try { return JSON.parse(localStorage.getItem(KEY) ?? 'null'); } catch { return null; } },
  set(v) { try { localStorage.setItem(KEY, JSON.stringify(v)); } catch { /* private mode: the link's pid still works */ } },
  clear() { try { localStorage.removeItem(KEY); } catch { /* nothing */ } },
};
/** Answers typed but not yet taken by the server, per phase. */
const draft = {
  key: (phase) => `${KEY}-draft-${phase}`,
  get(phase) { try { return JSON.parse(localStorage.getItem(draft.key(phase)) ?? '{}'); } catch { return {}; } },
  set(phase, answers) { try { localStorage.setItem(draft.key(phase), JSON.stringify(answers)); } catch { /* nothing */ } },
  clear(phase) { try { localStorage.removeItem(draft.key(phase)); } catch { /* nothing */ } },
};

// ---- talking to the server -------------------------------------------------

const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
let failures = 0;
/** The connection banner: shown while requests fail, then briefly "back". */
function netState(text, state) {
  const el = $('net');
  el.hidden = !text;
  el.textContent = text ?? '';
  el.dataset.state = state ?? '';
  document.body.dataset.net = state ?? 'ok';
}

/**
 * One request to the study's server, retried until the server answers with
 * anything but a 5xx (a network error, 5xx or 429 waits 1, 2, 4 … 15 s and
 * tries again, saying so). Resolves with `{status, body}` (JSON if it parses).
 */
async function request(method, path, body) {
  let wait = 1000;
  for (let attempt = 1; ; attempt++) {
    let why;
    try {
      const r = await fetch(api(path), {
        method,
        cache: 'no-store',
        headers: body === undefined ? {} : { 'Content-Type': 'application/json' },
        body: body === undefined ? undefined : JSON.stringify(body),
      });
      const text = await r.text();
      if (r.status < 500 && r.status !== 429) {
        if (failures) {
          failures = 0;
          netState('Connected again.', 'ok');
          setTimeout(() => { if (!failures) netState(null); }, 2500);
        }
        let parsed = text;
        try { parsed = JSON.parse(text); } catch { /* kept as text */ }
        return { status: r.status, body: parsed };
      }
      why = `the server answered ${r.status}`;
    } catch (e) {
      why = 'no connection to the study server';
    }
    failures++;
    document.body.dataset.netRetries = String(failures);
    const s = Math.round(wait / 1000);
    netState(`Connection problem (${why}). Trying again in ${s} s (attempt ${attempt + 1}). `
      + 'Nothing you entered is lost; please keep this page open.', 'retrying');
    await sleep(wait);
    wait = Math.min(wait * 2, 15000);
  }
}

let token = null;
let state = null;

/** Arrives with the link's participant id: the server's state, with a token. */
async function arrive() {
  let pid = link.pid;
  if (!pid) {
    // No participant id in the link (a researcher trying the study): one of
    // this browser's own, so a reload is still the same participant.
    pid = saved.get()?.pid ?? `anon-${crypto.getRandomValues(new Uint32Array(2)).join('')}`;
  }
  const body = { pid };
  if (link.study_id) body.study_id = link.study_id;
  if (link.session_id) body.session_id = link.session_id;
  const r = await request('POST', 'arrive', body);
  if (r.status !== 200 || typeof r.body !== 'object' || !r.body.token) {
    throw new Error(message(r) || `the study server refused the arrival (HTTP ${r.status})`);
  }
  token = r.body.token;
  saved.set({ token, pid });
  return r.body;
}

/** The server's state of this participant; arrives again if the token is unknown. */
async function fetchState() {
  const r = await request('GET', `state?token=${encodeURIComponent(token)}`);
  if (r.status === 200 && typeof r.body === 'object') return r.body;
  if ([400, 401, 403, 404, 410].includes(r.status)) {
    saved.clear();
    return arrive();
  }
  throw new Error(message(r) || `HTTP ${r.status}`);
}

/** The text of an error answer. */
function message(r) {
  if (typeof r.body === 'string') return r.body.trim();
  return r.body?.error ?? r.body?.message ?? '';
}

/**
 * Posts the step of `phase` (with `answers`); resolves with the new state.
 * 409 (the server is in another phase: a double click, or a step that was
 * taken but whose answer was lost) answers with the current state, which is
 * shown; 400 (answers refused) throws an Error whose `field` names the answer.
 */
async function post(phase, answers) {
  const body = { token, phase };
  if (answers !== undefined) body.answers = answers;
  const r = await request('POST', 'step', body);
  if (r.status === 200 && typeof r.body === 'object') {
    // A quiz answered wrongly comes back with the answers kept, to correct.
    if (r.body.phase !== phase) draft.clear(phase);
    return r.body;
  }
  if (r.status === 409 && typeof r.body === 'object' && r.body.phase) return r.body;
  if (r.status === 409) return fetchState();
  if ([401, 403, 404].includes(r.status)) { saved.clear(); return arrive(); }
  const e = new Error(message(r) || `the server refused this step (HTTP ${r.status})`);
  // The server names the answer: `answers.ID is …`.
  e.field = r.body?.field ?? e.message.match(/\banswers\.([\w-]+)/)?.[1];
  throw e;
}

// ---- the page ----------------------------------------------------------------

let config = null;
let shown = null;        // the key of what is drawn (phase, and the mission's team and index)
let poller = null;       // the state poll of the lobby and the mission
let mission = null;      // the mounted Mission, if any

const el = (tag, attrs = {}, ...children) => {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === undefined || v === null || v === false) continue;
    if (k === 'text') e.textContent = v;
    else if (k.startsWith('on')) e.addEventListener(k.slice(2), v);
    else e.setAttribute(k, v === true ? '' : String(v));
  }
  for (const c of children.flat()) if (c !== null && c !== undefined) e.append(c);
  return e;
};
/** Text from the config as paragraphs (never as markup). */
const paragraphs = (text) => el('div', { class: 'text' },
  String(text ?? '').split(/\n\s*\n/).map((p) => p.trim()).filter(Boolean).map((p) => el('p', { text: p })));
const text = (k, fallback) => config?.texts?.[k] ?? fallback;

/** The participant's steps, as the progress indicator counts them. */
function steps() {
  const s = [];
  if (config?.screening?.length) s.push(['screening', 'Eligibility']);
  s.push(['consent', 'Consent'], ['check', 'Browser check'], ['instructions', 'Instructions']);
  if (config?.quiz?.length) s.push(['quiz', 'Quiz']);
  if (config?.practice?.mission) s.push(['practice', 'Practice']);
  s.push(['lobby', 'Waiting room'], ['mission', 'Mission']);
  if (config?.survey?.length) s.push(['survey', 'Survey']);
  s.push(['done', 'Finish']);
  return s;
}
function progress(phase) {
  const all = steps();
  const i = all.findIndex(([p]) => p === phase);
  const n = all.length;
  let label = i >= 0 ? all[i][1] : phase;
  if ((phase === 'mission' || phase === 'lobby') && state?.of > 1) label += ` (mission ${state.index + 1} of ${state.of})`;
  $('progress-text').textContent = i >= 0 ? `Step ${i + 1} of ${n}: ${label}` : label;
  $('progress').max = n;
  $('progress').value = i >= 0 ? i + 1 : 0;
}

/** Replaces the page's content with `nodes`, a heading first (focused, so it is read out). */
function screen(phase, title, ...nodes) {
  root.dataset.phase = phase;
  document.body.dataset.phase = phase;
  const h = el('h1', { tabindex: '-1', text: title });
  root.replaceChildren(h, ...nodes.flat().filter((n) => n !== null && n !== undefined));
  document.title = `${title} · ${config?.title ?? 'Study'}`;
  progress(phase);
  h.focus();
}

function stopPolling() { if (poller) { clearInterval(poller); poller = null; } }

/** Destroys the mounted mission (its seat, if hosted and not over, is left). */
function unmount() {
  if (mission) { try { mission.destroy(); } catch { /* gone already */ } }
  mission = null;
  $('mission-box').hidden = true;
  $('mission-box').replaceChildren();
  root.hidden = false;
}

/** Shows `s` (the server's state), unless it is what is shown already. */
function show(s) {
  state = s;
  // A refused quiz comes back as the quiz, with fewer attempts left: drawn again.
  const key = s.phase === 'mission' ? `mission:${s.team}:${s.index ?? 0}`
    : s.phase === 'quiz' ? `quiz:${s.attempts_left}` : s.phase;
  if (s.phase === 'lobby' && shown === key) return lobbyUpdate(s);
  if (shown === key) return;
  shown = key;
  stopPolling();
  unmount();
  const render = RENDER[s.phase];
  if (!render) return screen(s.phase, 'Please wait', el('p', { text: `The study is in a step this page does not know (${s.phase}). Please reload the page.` }));
  render(s);
}

/** A step's button: disables itself while the step is posted, then shows the answer. */
function stepButton(label, phase, answers, attrs = {}) {
  const b = el('button', { type: 'button', ...attrs, text: label });
  b.addEventListener('click', async () => {
    b.disabled = true;
    try { show(await post(phase, typeof answers === 'function' ? await answers() : answers)); } catch (e) { fail(e); b.disabled = false; }
  });
  return b;
}

/** A failure the participant should read (with the field, if one was named). */
function fail(e, form) {
  console.warn('study:', e);
  let box = root.querySelector('.error');
  if (!box) { box = el('p', { class: 'error', role: 'alert' }); root.querySelector('h1').after(box); }
  box.textContent = e.message;
  if (form && e.field) {
    const fs = form.querySelector(`fieldset[data-id="${CSS.escape(e.field)}"]`);
    if (fs) { fs.setAttribute('aria-invalid', 'true'); fs.querySelector('input, textarea')?.focus(); }
  }
}

// ---- questions (screening, quiz, survey) -----------------------------------

const optionsOf = (q) => (q.options ?? []).map((o) => (typeof o === 'object' ? { value: o.value ?? o.label, label: o.label ?? o.value } : { value: o, label: o }));

/** A fieldset for question `q` (`kind`: choice by default, text, scale), filled from `value`. */
function question(q, n, value) {
  const id = `q-${q.id}`;
  const kind = q.kind ?? 'choice';
  const fs = el('fieldset', { 'data-id': q.id, 'data-kind': kind });
  fs.append(el('legend', { id: `${id}-text`, text: `${n}. ${q.text}${q.required === false ? ' (optional)' : ''}` }));
  if (kind === 'text') {
    const ta = el('textarea', { id, name: q.id, 'aria-labelledby': `${id}-text`, maxlength: q.max_chars ?? 2000 });
    ta.value = value ?? '';
    fs.append(ta);
  } else if (kind === 'scale') {
    const min = Number(q.min ?? 1), max = Number(q.max ?? 7);
    const labels = optionsOf(q);
    const row = el('div', { class: 'scale', role: 'radiogroup', 'aria-labelledby': `${id}-text` });
    for (let v = min; v <= max; v++) {
      row.append(el('label', { class: 'option' },
        el('input', { type: 'radio', name: q.id, value: v, checked: Number(value) === v && value !== undefined && value !== '' }),
        el('span', { text: String(v) })));
    }
    fs.append(row);
    if (labels.length >= 2) {
      fs.append(el('div', { class: 'scale-ends', 'aria-hidden': 'true' },
        el('span', { text: `${min}: ${labels[0].label}` }), el('span', { text: `${max}: ${labels[labels.length - 1].label}` })));
      fs.querySelector('legend').append(` (${min} = ${labels[0].label}, ${max} = ${labels[labels.length - 1].label})`);
    }
  } else {
    const group = el('div', { role: 'radiogroup', 'aria-labelledby': `${id}-text` });
    for (const o of optionsOf(q)) {
      group.append(el('label', { class: 'option' },
        el('input', { type: 'radio', name: q.id, value: o.value, checked: value !== undefined && String(value) === String(o.value) }),
        el('span', { text: o.label })));
    }
    fs.append(group);
  }
  return fs;
}

/** The answers in `form`: id → value (a scale's as a number); unanswered choices missing. */
function answersOf(form, questions) {
  const a = {};
  for (const q of questions) {
    const kind = q.kind ?? 'choice';
    if (kind === 'text') {
      const v = form.querySelector(`textarea[name="${CSS.escape(q.id)}"]`)?.value ?? '';
      if (v.trim()) a[q.id] = v;
      continue;
    }
    const checked = form.querySelector(`input[name="${CSS.escape(q.id)}"]:checked`);
    if (!checked) continue;
    a[q.id] = kind === 'scale' ? Number(checked.value) : (optionsOf(q).find((o) => String(o.value) === checked.value)?.value ?? checked.value);
  }
  return a;
}

/** A form of `questions` that posts the `phase` step with the answers (all but text ones required). */
function questionForm(phase, questions, submitLabel, before = []) {
  const kept = draft.get(phase);
  const form = el('form', { novalidate: true, 'aria-describedby': 'form-note' });
  questions.forEach((q, i) => form.append(question(q, i + 1, kept[q.id])));
  const button = el('button', { type: 'submit', text: submitLabel });
  const optional = questions.some((q) => q.required === false);
  form.append(el('p', { id: 'form-note', class: 'note',
    text: optional ? 'Answer every question not marked optional, then continue.' : 'Answer every question, then continue.' }), button);
  form.addEventListener('input', () => draft.set(phase, answersOf(form, questions)));
  form.addEventListener('change', () => draft.set(phase, answersOf(form, questions)));
  form.addEventListener('submit', async (ev) => {
    ev.preventDefault();
    const answers = answersOf(form, questions);
    form.querySelectorAll('fieldset').forEach((f) => f.removeAttribute('aria-invalid'));
    const missing = questions.find((q) => q.required !== false
      && (answers[q.id] === undefined || ((q.kind ?? 'choice') === 'text' && !answers[q.id].trim())));
    if (missing) {
      const e = new Error(`Please answer question ${questions.indexOf(missing) + 1} ("${missing.text}").`);
      e.field = missing.id;
      return fail(e, form);
    }
    button.disabled = true;
    try { show(await post(phase, answers)); } catch (e) { fail(e, form); button.disabled = false; }
  });
  return [...before, form];
}

// ---- the browser and connection check ----------------------------------------

/** WebGL2 and WebGPU in this browser, and the round trip to the study server (median of a few). */
async function runChecks() {
  let webgl2 = false;
  try { webgl2 = !!document.createElement('canvas').getContext('webgl2'); } catch { webgl2 = false; }
  let webgpu = false;
  if (navigator.gpu) {
    try {
      const adapter = await Promise.race([navigator.gpu.requestAdapter(), sleep(3000).then(() => null)]);
      webgpu = !!adapter;
    } catch { webgpu = false; }
  }
  const times = [];
  for (let i = 0; i < 6; i++) {
    const t0 = performance.now();
    await request('GET', `state?token=${encodeURIComponent(token)}`);
    times.push(performance.now() - t0);
  }
  // The first request may open the connection: the median of the others.
  const rest = times.slice(1).sort((a, b) => a - b);
  const latency_ms = Math.round(rest[Math.floor(rest.length / 2)]);
  return { webgl2, webgpu, latency_ms };
}

// ---- missions ----------------------------------------------------------------

/** Whether this build's mission config knows `tutorial` (a guided training mission). */
function knowsTutorial(mission) {
  try { resolveConfig({ mode: 'solo', mission, tutorial: true }); return true; } catch { return false; }
}

/** Mounts `cfg` full-page under the study's bar; resolves with the Mission once started. */
async function mount(cfg) {
  await load();
  unmount();
  root.hidden = true;
  const box = $('mission-box');
  box.hidden = false;
  mission = await Mission.create(box, cfg);
  globalThis.usarMission = mission;
  return mission;
}

// ---- the phases --------------------------------------------------------------

const RENDER = {
  screening(s) {
    screen('screening', 'Before we start', questionForm('screening', config.screening ?? [], 'Continue',
      [paragraphs(text('screening', 'A few questions to check that you can take part in this study. Your answers are used only for that.'))]));
  },

  consent() {
    const consent = text('consent', 'Please read the study information.');
    screen('consent', 'Consent',
      paragraphs(consent),
      // The question, unless the consent text ends with it.
      /\?\s*$/.test(consent) ? null : el('p', { text: 'Do you agree to take part in this study?' }),
      stepButton('I agree', 'consent', { agree: true }, { id: 'agree' }),
      el('button', {
        type: 'button', class: 'secondary', id: 'decline', text: 'I do not agree',
        onclick: (ev) => {
          const b = ev.currentTarget;
          const sure = el('p', { role: 'alert' }, 'You chose not to take part. Thank you for your time. ',
            stepButton('Yes, I do not take part', 'consent', { agree: false }, { id: 'decline-confirm', class: 'secondary' }),
            el('button', { type: 'button', text: 'Go back', onclick: () => { sure.remove(); b.disabled = false; b.focus(); } }));
          b.disabled = true;
          b.after(sure);
          sure.querySelector('button').focus();
        },
      }));
  },

  async check() {
    const list = el('ul', { class: 'checks', 'aria-live': 'polite' }, el('li', { text: 'Checking your browser and connection\u2026' }));
    screen('check', 'Browser and connection check', el('p', { text: 'The mission needs 3D graphics (WebGL2 or WebGPU) and a steady connection.' }), list);
    const r = await runChecks();
    if (shown !== 'check') return;
    const gfxOk = r.webgl2 || r.webgpu;
    const maxMs = config.check?.max_latency_ms ?? 500;
    list.replaceChildren(
      el('li', { 'data-ok': String(r.webgl2), 'data-check': 'webgl2', text: `WebGL2: ${r.webgl2 ? 'available' : 'not available'}` }),
      el('li', { 'data-ok': String(r.webgpu), 'data-check': 'webgpu', text: `WebGPU: ${r.webgpu ? 'available' : 'not available'}` }),
      el('li', { 'data-ok': String(r.latency_ms <= maxMs), 'data-check': 'latency', text: `Round trip to the server: ${r.latency_ms} ms` }));
    root.dataset.webgl2 = r.webgl2;
    root.dataset.latencyMs = r.latency_ms;
    if (!gfxOk) {
      list.after(el('p', { class: 'error', role: 'alert', text: 'This browser cannot show the mission (neither WebGL2 nor WebGPU is available). '
        + 'If you can, try a current Chrome, Edge or Firefox with hardware acceleration on.' }));
    }
    root.append(stepButton('Continue', 'check', r, { id: 'continue' }));
    root.querySelector('#continue').focus();
  },

  instructions() {
    screen('instructions', 'Instructions',
      paragraphs(text('instructions', 'You will play a search-and-rescue mission with two teammates.')),
      el('ul', { class: 'keys' },
        el('li', { text: 'W or \u2191: forward (hold Shift for faster); A/D or \u2190/\u2192: turn' }),
        el('li', { text: 'Space: triage, clear rubble, evacuate; E: pick up or put down a victim' }),
        el('li', { text: '1\u20138: place a marker; Enter: chat with the team' })),
      stepButton('Continue', 'instructions', undefined, { id: 'continue' }));
  },

  quiz(s) {
    const n = config.quiz?.length ?? 0;
    const pass = config.quiz_pass ?? n;
    const need = pass >= n ? (n === 1 ? 'the question right' : 'all of them right') : `${pass} of the ${n} right`;
    const before = [paragraphs(text('quiz', `A few questions about the instructions. You need ${need} to continue.`))];
    const left = s.attempts_left;
    if (left !== undefined) {
      before.push(el('p', { id: 'attempts', 'data-left': left, 'aria-live': 'polite',
        text: `${s.wrong?.length || s.failed ? 'Some answers were not right. ' : ''}Attempts left: ${left}.` }));
    }
    screen('quiz', 'Quiz', questionForm('quiz', config.quiz ?? [], 'Check my answers', before));
    if (s.wrong?.length) {
      for (const id of s.wrong) root.querySelector(`fieldset[data-id="${CSS.escape(id)}"]`)?.setAttribute('aria-invalid', 'true');
    }
    root.dataset.attemptsLeft = left ?? '';
  },

  practice() {
    const p = config.practice ?? {};
    const start = el('button', { type: 'button', id: 'start-practice', text: 'Start the practice' });
    screen('practice', 'Practice',
      paragraphs(text('practice', 'First a short practice mission on the training map, with AI teammates, to learn the controls. '
        + 'Your score here does not count.')),
      start);
    start.addEventListener('click', async () => {
      start.disabled = true;
      const cfg = { mode: 'solo', mission: p.mission ?? 'training', advisor: p.advisor ?? 'off', forecast: false };
      if (p.mission_steps) cfg.missionSteps = p.mission_steps;
      if (p.speed) cfg.speed = p.speed;
      if (p.role) cfg.role = p.role;
      if (p.seed !== undefined) cfg.seed = p.seed;
      if (p.tutorial !== false && knowsTutorial(cfg.mission)) cfg.tutorial = p.tutorial ?? true;
      try {
        const m = await mount(cfg);
        const ended = new Promise((resolve) => m.on('end', (e) => resolve(e.summary)));
        m.start();
        const summary = await ended;
        unmount();
        screen('practice', 'Practice over',
          el('p', { id: 'practice-score', 'data-score': summary.score, text: `Practice over: your team scored ${summary.score}. Next: the team mission with two other participants.` }),
          stepButton('Continue', 'practice', undefined, { id: 'continue' }));
      } catch (e) {
        unmount();
        start.disabled = false;
        fail(new Error(`The practice could not start: ${e.message ?? e}`));
      }
    });
  },

  lobby(s) {
    const nodes = [
      paragraphs(text('lobby', 'Please wait here while a team forms. The mission starts as soon as enough participants have arrived. Keep this page open.')),
      el('p', { class: 'count', id: 'lobby-count', 'aria-live': 'polite' }),
      el('p', { id: 'lobby-countdown' }),
    ];
    if (config.roles === 'lobby') nodes.push(rolePicker(s));
    screen('lobby', 'Waiting room', nodes);
    lobbyUpdate(s);
    poller = setInterval(poll, 1000);
  },

  mission(s) { startMission(s); },

  survey() {
    screen('survey', 'A few questions', questionForm('survey', config.survey ?? [], 'Submit',
      [paragraphs(text('survey', 'Please tell us about the mission you just played.'))]));
  },

  done(s) {
    stopPolling();
    const nodes = [paragraphs(s.message || text(`done_${s.outcome}`, text('done', 'Thank you for taking part.')))];
    if (s.code) {
      nodes.push(el('p', {}, 'Your completion code: ', el('span', { class: 'code', id: 'code', 'data-outcome': s.outcome ?? '', text: s.code })),
        el('button', { type: 'button', class: 'secondary', text: 'Copy the code',
          onclick: (ev) => navigator.clipboard?.writeText(s.code).then(() => { ev.currentTarget.textContent = 'Copied'; }, () => {}) }));
      if (link.pid) {
        nodes.push(el('p', {}, el('a', { class: 'button', id: 'prolific',
          href: `https://app.prolific.com/submissions/complete?cc=${encodeURIComponent(s.code)}`, text: 'Return to Prolific' }),
          ' (this submits your code).'));
      }
    }
    const title = { completed: 'Thank you', declined: 'Thank you for your time' }[s.outcome] ?? 'The study has ended';
    screen('done', title, nodes);
    root.dataset.outcome = s.outcome ?? '';
    for (const p of ['screening', 'quiz', 'survey']) draft.clear(p);
  },
};

/** The roles to choose from, when the study lets the lobby choose (posted as the lobby's step). */
function rolePicker(s) {
  const names = config.role_names ?? ['medic', 'engineer', 'transporter'];
  const fs = el('fieldset', { 'data-id': 'role' }, el('legend', { id: 'role-text', text: 'Which role would you like to play?' }));
  const group = el('div', { role: 'radiogroup', 'aria-labelledby': 'role-text' });
  for (const r of names) {
    group.append(el('label', { class: 'option' },
      el('input', { type: 'radio', name: 'role', value: r, checked: s.role_pick === r }), el('span', { text: r })));
  }
  fs.append(group, el('p', { class: 'note', id: 'role-note', 'aria-live': 'polite',
    text: 'You get this role if no teammate chose it first.' }));
  group.addEventListener('change', async (ev) => {
    try {
      show(await post('lobby', { role: ev.target.value }));
      $('role-note').textContent = `You asked for the ${ev.target.value} role.`;
    } catch (e) { fail(e); }
  });
  return fs;
}

function lobbyUpdate(s) {
  const waiting = s.waiting ?? 0;
  const people = s.people ?? config?.people ?? waiting + (s.needed ?? 0);
  const count = $('lobby-count');
  if (count) {
    const t = `${Math.min(waiting, people)} of ${people} participants here`;
    if (count.textContent !== t) count.textContent = t;
    count.dataset.waiting = waiting;
    count.dataset.people = people;
  }
  lobbyDeadline = s.deadline_ms && s.now_ms ? performance.now() + (s.deadline_ms - s.now_ms) : null;
  tick();
}
let lobbyDeadline = null;
function tick() {
  const cd = $('lobby-countdown');
  if (!cd || lobbyDeadline === null) { if (cd) cd.textContent = ''; return; }
  const left = Math.max(0, Math.round((lobbyDeadline - performance.now()) / 1000));
  const mm = Math.floor(left / 60), ss = String(left % 60).padStart(2, '0');
  cd.textContent = left > 0 ? `Time left to form a team: ${mm}:${ss}` : 'The waiting time is over; one moment\u2026';
  cd.dataset.left = left;
}

let polling = false;
/** One poll of the state (the lobby's count and phase, the mission's end). */
async function poll() {
  if (polling) return;
  polling = true;
  try { show(await fetchState()); } catch (e) { console.warn('study: poll', e); } finally { polling = false; }
}

/** The team mission: hosted play on the seat the server assigned, with its resume token. */
async function startMission(s) {
  const name = s.role ? s.role[0].toUpperCase() + s.role.slice(1) : 'Player';
  const cfg = { mode: 'play', team: s.team, name };
  if (s.role) cfg.role = s.role;
  if (s.resume) cfg.resume = s.resume;
  if (s.mission) cfg.mission = s.mission;
  if (Number.isInteger(s.speed) && s.speed > 0) cfg.speed = s.speed;
  if (s.mission_steps) cfg.missionSteps = s.mission_steps;
  if (s.planning !== undefined) cfg.planning = s.planning;
  const key = shown;
  let ended = false;
  root.dataset.phase = 'mission';
  document.body.dataset.phase = 'mission';
  document.title = `Mission · ${config?.title ?? 'Study'}`;
  progress('mission');
  const over = (summary) => {
    if (shown !== key || ended) return;
    ended = true;
    unmount();
    screen('mission', 'Mission over',
      el('p', { id: 'mission-over', 'data-score': summary?.score ?? '', text: `The mission is over${summary ? ` (your team scored ${summary.score})` : ''}. Saving; one moment\u2026` }));
    // The server moves on (survey, the next mission, or the end) once it has the log.
    stopPolling();
    poller = setInterval(poll, 1000);
  };
  try {
    const m = await mount(cfg);
    if (shown !== key) { unmount(); return; }
    document.body.dataset.team = s.team;
    document.body.dataset.role = s.role ?? '';
    m.on('end', (e) => over(e.summary));
    m.start();
  } catch (e) {
    if (shown !== key) return;
    unmount();
    screen('mission', 'The mission could not start', el('p', { class: 'error', role: 'alert', text: String(e.message ?? e) }),
      el('button', { type: 'button', text: 'Try again', onclick: () => { shown = null; show(state); } }));
  }
  // While it runs, a slow poll follows the server (a removal, the end of the study).
  if (shown === key && !ended) {
    stopPolling();
    poller = setInterval(poll, 5000);
  }
}

// ---- start -------------------------------------------------------------------

async function boot() {
  if (!study) {
    screen('error', 'No study', el('p', { text: 'This link names no study. Please use the link you were given.' }));
    return;
  }
  const c = await request('GET', 'config');
  if (c.status !== 200 || typeof c.body !== 'object') {
    screen('error', 'Study not found', el('p', { text: `There is no study "${study}" on this server (${message(c) || 'HTTP ' + c.status}). Please check the link.` }));
    return;
  }
  config = c.body;
  $('study-title').textContent = config.title ?? study;
  const mine = saved.get();
  // A token issued for another participant id (two people on one browser) is not used.
  if (mine?.token && (!link.pid || mine.pid === link.pid)) {
    token = mine.token;
    show(await fetchState());
  } else {
    show(await arrive());
  }
  setInterval(tick, 500);
}

boot().catch((e) => {
  console.error(e);
  screen('error', 'Something went wrong', el('p', { class: 'error', role: 'alert', text: `${e.message ?? e}. Please reload the page; your progress is kept.` }));
});
