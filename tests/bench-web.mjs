// The browser client's budgets, measured in Debian's headless Chromium
// (WebGL2 on SwiftShader) through playwright-core. Run by
// scripts/bench-web.sh (and `usar bench web`), which builds the page first:
//
//   node tests/bench-web.mjs --bin PATH/TO/usar [--json] [--seconds S] [--windows N]
//
// It serves the repository with `usar serve` on a free port and measures:
// - bundle_gz_bytes: the first load of the page, every file the page fetches
//   before its first frame (index.html, static/style.css, the JS glue and the
//   wasm of static/pkg), each gzipped at level 9, summed;
// - first_frame_ms: `#perf[data-first-frame-ms]`, the page's clock
//   (performance.now(), zero at navigation start) at the end of its first
//   drawn frame, on a cold load (fresh browser profile);
// - frame_ms: per page mode at 1× speed, the median over 30-frame windows of
//   the page's own CPU time per frame. The page publishes the running mean
//   `#perf[data-frame-ms-avg]` with the count `data-frames` every 30 frames;
//   the mean of each window comes from two consecutive publications. Windows
//   start after the page's own warm-up of 30 frames (shader compilation,
//   first uploads) and are collected for at least S seconds (default 5) and
//   at least N windows (default 3). Headless Chromium rasterizes WebGL2 on the
//   CPU (SwiftShader), so the frame rate is low (a few to 15 frames/s) while
//   the page's own CPU time per frame is small; the table prints both.
//
// - forecast: what the page fetches after its first frame for the projected
//   score (runtime_gz_bytes: static/forecast/, the tract module and its
//   glue; models_gz_bytes: static/models/), total_gz_bytes (first load plus
//   the runtime, the 6 MB budget; models have their own 4 MB), and ms, the
//   page's own `#perf[data-forecast-ms]` over N forecasts (default 20) of a
//   solo mission at speed 40. The model reads all 90 windows every time
//   (zeros after the current one), so each costs what a forecast over a full
//   15-minute history does.
//
// With --json it prints exactly one JSON line
//   {"bundle_gz_bytes": N, "first_frame_ms": X, "frame_ms": {"solo": X, "watch": X, "graph": X},
//    "forecast": {"runtime_gz_bytes": N, "models_gz_bytes": N, "total_gz_bytes": N,
//                 "ms": {"median": X, "p95": X, "n": N}}}
// and otherwise a table with the budgets. Progress goes to stderr;
// BENCH_WEB_DEBUG=1 also logs the raw #perf samples there.
import { spawn } from 'node:child_process';
import { mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join, dirname } from 'node:path';
import { fileURLToPath } from 'node:url';
import { gzipSync } from 'node:zlib';
import { chromium } from 'playwright-core';

const root = join(dirname(fileURLToPath(import.meta.url)), '..');

/** Page modes and their URLs, at 1× speed. */
const MODES = {
  solo: 'index.html?mode=solo&mission=saturn-a&role=medic&seed=1',
  watch: 'index.html?mode=watch&mission=saturn-a&seed=1',
  graph: 'index.html?mode=graph&region=right&seed=1',
};
/** The budgets (README, "Performance"). */
const LIMITS = {
  bundle_gz_bytes: 3_000_000, first_frame_ms: 2000, frame_ms: 4,
  total_gz_bytes: 6_000_000, models_gz_bytes: 4_000_000, forecast_ms: 10,
};
/** The page whose forecasts are timed: windows every 0.25 s. */
const FORECAST_PAGE = `${'index.html?mode=solo&mission=saturn-a&role=medic&seed=1'}&speed=40`;
const WARM_UP_FRAMES = 30;

function parseArgs(argv) {
  const o = { json: false, seconds: 5, windows: 3, forecasts: 20, bin: process.env.USAR_BIN };
  for (let i = 0; i < argv.length; i++) {
    const a = argv[i];
    if (a === '--json') o.json = true;
    else if (a === '--seconds') o.seconds = Number(argv[++i]);
    else if (a === '--windows') o.windows = Number(argv[++i]);
    else if (a === '--forecasts') o.forecasts = Number(argv[++i]);
    else if (a === '--bin') o.bin = argv[++i];
    else throw new Error(`unknown argument ${a} (expected --json, --seconds S, --windows N, --forecasts N, --bin PATH)`);
  }
  if (!(o.seconds > 0)) throw new Error('--seconds must be a positive number');
  if (!(Number.isInteger(o.windows) && o.windows >= 1)) throw new Error('--windows must be a whole number >= 1');
  if (!(Number.isInteger(o.forecasts) && o.forecasts >= 1)) throw new Error('--forecasts must be a whole number >= 1');
  if (!o.bin) throw new Error('--bin PATH (or USAR_BIN) must name the usar binary');
  return o;
}

const log = (...a) => console.error('bench-web:', ...a);

/** `usar serve --port 0` on the repository; resolves to [process, base URL]. */
function serve(bin) {
  const server = spawn(bin, ['serve', '--port', '0', '--dir', root], { stdio: ['ignore', 'pipe', 'inherit'] });
  return new Promise((resolve, reject) => {
    let out = '';
    server.stdout.on('data', (d) => {
      out += d;
      const m = out.match(/http:\/\/127\.0\.0\.1:\d+\//);
      if (m) resolve([server, m[0]]);
    });
    server.on('error', reject);
    server.on('exit', (c) => reject(new Error(`usar serve exited with ${c}`)));
    setTimeout(() => reject(new Error('usar serve did not print its URL')), 20000);
  });
}

/** Throws when the page reported an error on `#status`. */
async function checkStatus(page, url) {
  const error = await page.evaluate(() => document.querySelector('#status')?.dataset.error);
  if (error) throw new Error(`${url}: the page failed: ${error}`);
}

async function waitFirstFrame(page, url) {
  try {
    await page.waitForFunction(
      () => document.querySelector('#perf')?.dataset.firstFrameMs || document.querySelector('#status')?.dataset.error,
      null, { timeout: 60000 });
  } catch (e) {
    throw new Error(`${url}: no first frame within 60 s (${e.message})`);
  }
  await checkStatus(page, url);
  return Number(await page.locator('#perf').getAttribute('data-first-frame-ms'));
}

/** Cold first load: the gzipped size of what the page fetched, and its first frame. */
async function firstLoad(browser, base) {
  const page = await browser.newPage();
  const bodies = [];
  page.on('response', (r) => {
    if (r.url().startsWith(base) && r.ok()) bodies.push(body(r));
  });
  const url = base + MODES.solo;
  await page.goto(url);
  const firstFrameMs = await waitFirstFrame(page, url);
  // Only what was requested before the first frame ended: the forecaster
  // starts loading right after it.
  const early = new Set(await page.evaluate((t) => performance.getEntriesByType('resource')
    .filter((e) => e.startTime <= t).map((e) => new URL(e.name).pathname), firstFrameMs));
  const files = (await gzipped(bodies)).filter((f) => f.path === '/index.html' || early.has(f.path));
  const backend = (await page.locator('#backend').textContent())?.trim();
  await page.close();
  for (const want of ['/index.html', '/static/style.css', '.js', '.wasm']) {
    if (!files.some((f) => f.path.endsWith(want))) {
      throw new Error(`the first load fetched no ${want} (got ${files.map((f) => f.path).join(', ')})`);
    }
  }
  return { files, firstFrameMs, backend };
}

/** A response's [path, body], or null when the page closed before its body
 * arrived (a model fetched after the first frame, when the bench has moved
 * on): such a rejection must not end the bench as an unhandled one. */
function body(r) {
  return r.body().then((b) => [new URL(r.url()).pathname, b], () => null);
}

/** [path, body] promises as {path, bytes, gz_bytes}. */
async function gzipped(bodies) {
  return (await Promise.all(bodies)).filter((x) => x !== null).map(([path, body]) => ({
    path: path === '/' ? '/index.html' : path,
    bytes: body.length,
    gz_bytes: gzipSync(body, { level: 9 }).length,
  }));
}

/** The forecaster: what the page fetches for it, and its own time per forecast (see the header). */
async function forecastLoad(browser, base, forecasts) {
  const page = await browser.newPage();
  const bodies = [];
  page.on('response', (r) => {
    if (r.url().startsWith(base) && r.ok()) bodies.push(body(r));
  });
  // One sample per forecast: #perf's figure is set just before #forecast's window.
  await page.addInitScript(() => {
    window.__forecastMs = [];
    const watch = (f) => new MutationObserver((records) => {
      for (const _ of records) window.__forecastMs.push(Number(document.querySelector('#perf').dataset.forecastMs));
    }).observe(f, { attributes: true, attributeFilter: ['data-window'] });
    // The API puts the mission's screen (and #forecast) in after the page loaded.
    document.addEventListener('DOMContentLoaded', () => {
      const found = new MutationObserver(() => {
        const f = document.querySelector('#forecast');
        if (!f) return;
        found.disconnect();
        watch(f);
      });
      found.observe(document.body, { childList: true, subtree: true });
    });
  });
  const url = base + FORECAST_PAGE;
  await page.goto(url);
  await waitFirstFrame(page, url);
  try {
    await page.waitForFunction((n) => window.__forecastMs.length >= n ||
      document.querySelector('#forecast')?.dataset.state === 'failed', forecasts, { timeout: 120000 });
  } catch (e) {
    throw new Error(`${url}: fewer than ${forecasts} forecasts within 120 s (${e.message})`);
  }
  const state = await page.evaluate(() => [document.querySelector('#forecast').dataset.state,
    document.querySelector('#forecast').dataset.error]);
  if (state[0] !== 'ready') throw new Error(`${url}: the forecaster is ${state[0]}: ${state[1]}`);
  await checkStatus(page, url);
  const ms = (await page.evaluate(() => window.__forecastMs)).slice(0, forecasts).sort((a, b) => a - b);
  const files = await gzipped(bodies);
  await page.close();
  const sum = (dir) => files.filter((f) => f.path.startsWith(dir)).reduce((t, f) => t + f.gz_bytes, 0);
  const runtime = sum('/static/forecast/');
  const models = sum('/static/models/');
  if (!runtime || !models) throw new Error(`${url}: the page fetched no forecaster (${files.map((f) => f.path).join(', ')})`);
  return {
    runtime_gz_bytes: runtime,
    models_gz_bytes: models,
    ms: { median: round3(ms[ms.length >> 1]), p95: round3(ms[Math.min(ms.length - 1, Math.floor(ms.length * 0.95))]), n: ms.length },
  };
}

/** Median CPU time per frame of one page mode (see the header). */
async function frameTime(browser, base, mode, { seconds, windows: minWindows }) {
  const page = await browser.newPage();
  // Every publication of #perf, as (frames, running mean); the page sets all
  // #perf attributes of a frame in one go, before the observer runs.
  await page.addInitScript(() => {
    window.__perfSamples = [];
    // The mission's screen (and #perf) is put in by the API after the page
    // loaded: watch for it, then for #perf's publications.
    const watch = (el) => new MutationObserver(() => {
      const n = Number(el.dataset.frames);
      const avg = Number(el.dataset.frameMsAvg);
      const s = window.__perfSamples;
      if (n > 0 && Number.isFinite(avg) && (s.length === 0 || s[s.length - 1][0] !== n)) s.push([n, avg, performance.now()]);
    }).observe(el, { attributes: true });
    document.addEventListener('DOMContentLoaded', () => {
      const found = new MutationObserver(() => {
        const el = document.querySelector('#perf');
        if (!el) return;
        found.disconnect();
        watch(el);
      });
      found.observe(document.body, { childList: true, subtree: true });
    });
  });
  const url = base + MODES[mode];
  await page.goto(url);
  await waitFirstFrame(page, url);
  await page.waitForFunction((w) => Number(document.querySelector('#perf').dataset.frames) >= w,
    WARM_UP_FRAMES, { timeout: 60000 });
  const skip = await page.evaluate(() => window.__perfSamples.length);
  if (skip < 1) throw new Error(`${url}: #perf published no data-frames / data-frame-ms-avg`);
  const windows = () => page.evaluate((from) => window.__perfSamples.length - from - 1, skip - 1);
  const t0 = Date.now();
  const limit = seconds + 60 * minWindows;
  while (Date.now() - t0 < seconds * 1000 || (await windows()) < minWindows) {
    if (Date.now() - t0 > limit * 1000) throw new Error(`${url}: fewer than ${minWindows} frame windows in ${limit} s`);
    await page.waitForTimeout(100);
  }
  await checkStatus(page, url);
  const samples = (await page.evaluate(() => window.__perfSamples)).slice(skip - 1);
  await page.close();
  const means = [];
  for (let i = 1; i < samples.length; i++) {
    const [n0, a0] = samples[i - 1];
    const [n1, a1] = samples[i];
    means.push((a1 * n1 - a0 * n0) / (n1 - n0));
  }
  means.sort((a, b) => a - b);
  const mid = means.length >> 1;
  const median = means.length % 2 ? means[mid] : (means[mid - 1] + means[mid]) / 2;
  const last = samples[samples.length - 1];
  const fps = ((last[0] - samples[0][0]) * 1000) / (last[2] - samples[0][2]);
  if (process.env.BENCH_WEB_DEBUG) log(mode, JSON.stringify({ skip, samples, means }));
  return { median, windows: means.length, fps };
}

const kb = (n) => `${(n / 1000).toLocaleString('en-US', { maximumFractionDigits: 1 })} KB`;
const round3 = (x) => Math.round(x * 1000) / 1000;

async function main() {
  const opts = parseArgs(process.argv.slice(2));
  const [server, base] = await serve(opts.bin);
  const profile = mkdtempSync(join(tmpdir(), 'usar-bench-web-'));
  let browser;
  try {
    // The flags of the end-to-end tests (tests/e2e/harness.mjs).
    browser = await chromium.launchPersistentContext(profile, {
      executablePath: '/usr/bin/chromium',
      headless: true,
      viewport: { width: 1200, height: 700 },
      args: [
        '--headless', '--no-sandbox', '--disable-gpu', '--disable-dev-shm-usage',
        '--disable-background-networking', '--disable-component-update', '--disable-sync',
        '--no-first-run', '--enable-unsafe-swiftshader', '--use-angle=swiftshader',
      ],
    });
    log(`first load of ${base}${MODES.solo}`);
    const first = await firstLoad(browser, base);
    const frames = {};
    for (const mode of Object.keys(MODES)) {
      log(`frame time, ${mode} mode, at least ${opts.seconds} s`);
      frames[mode] = await frameTime(browser, base, mode, opts);
    }
    log(`forecaster: ${opts.forecasts} forecasts at ${FORECAST_PAGE}`);
    const forecast = await forecastLoad(browser, base, opts.forecasts);
    const bundle = first.files.reduce((s, f) => s + f.gz_bytes, 0);
    const result = {
      bundle_gz_bytes: bundle,
      first_frame_ms: first.firstFrameMs,
      frame_ms: Object.fromEntries(Object.entries(frames).map(([m, f]) => [m, round3(f.median)])),
      forecast: { ...forecast, total_gz_bytes: bundle + forecast.runtime_gz_bytes },
    };
    if (opts.json) {
      console.log(JSON.stringify(result));
    } else {
      const files = first.files.map((f) => `${f.path.split('/').pop()} ${kb(f.gz_bytes)}`).join(' + ');
      const ms = Object.values(result.frame_ms).map((x) => x.toFixed(1)).join(' / ');
      const windows = Object.entries(frames)
        .map(([m, f]) => `${m} ${f.windows} × 30 frames at ${f.fps.toFixed(0)} frames/s`).join(', ');
      console.log(`Browser budgets, headless Chromium (${first.backend}), ${base}`);
      console.log('');
      console.log('| budget | measured | limit |');
      console.log('|---|---|---|');
      console.log(`| first load, gzipped (${files}) | ${kb(result.bundle_gz_bytes)} | ${kb(LIMITS.bundle_gz_bytes)} |`);
      console.log(`| first drawn frame after navigation start (cold load) | ${result.first_frame_ms} ms | ${LIMITS.first_frame_ms} ms |`);
      console.log(`| CPU per frame at 1×, median (solo / watch / graph) | ${ms} ms | ${LIMITS.frame_ms} ms |`);
      const f = result.forecast;
      console.log(`| first load + forecasting runtime (${kb(f.runtime_gz_bytes)}), gzipped | ${kb(f.total_gz_bytes)} | ${kb(LIMITS.total_gz_bytes)} |`);
      console.log(`| forecasting models, gzipped | ${kb(f.models_gz_bytes)} | ${kb(LIMITS.models_gz_bytes)} |`);
      console.log(`| one forecast in the page (wasm), median / p95 of ${f.ms.n} | ${f.ms.median} / ${f.ms.p95} ms | ${LIMITS.forecast_ms} ms |`);
      console.log('');
      console.log(`Medians over ${windows}.`);
    }
  } finally {
    await browser?.close();
    server.kill();
    rmSync(profile, { recursive: true, force: true });
  }
}

main().catch((e) => {
  console.error(`bench-web: error: ${e.message}`);
  process.exit(1);
});
