// Shared set-up of the end-to-end tests: `usar serve` on a free port and
// Debian's Chromium (WebGL2 via SwiftShader) through playwright-core.
import { before, after } from 'node:test';
import assert from 'node:assert/strict';
import { spawn } from 'node:child_process';
import { mkdtempSync, mkdirSync, existsSync, rmSync, statSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join, dirname } from 'node:path';
import { fileURLToPath } from 'node:url';
import net from 'node:net';
import { inflateSync } from 'node:zlib';
import { chromium } from 'playwright-core';

export const root = join(dirname(fileURLToPath(import.meta.url)), '..', '..');
export const artifacts = join(root, 'tests', 'artifacts');
/**
 * Filled in by `before`: the server's base URL, the browser context, the usar binary and
 * the server's data directory (`--data`: session logs under `sessions/`).
 */
export const ctx = { base: '', browser: null, bin: '', data: '' };
/**
 * More arguments of the harness's `usar serve` (for example `--study FILE.toml`): a
 * test file pushes them at its top level, which runs before `before` starts the server.
 */
export const serverArgs = [];
let server, profile;
/** Browsers started by `launchBrowser`, closed in `after`. */
const extraBrowsers = [];

const chromiumArgs = [
  '--headless', '--no-sandbox', '--disable-gpu', '--disable-dev-shm-usage',
  '--disable-background-networking', '--disable-component-update', '--disable-sync',
  '--no-first-run', '--enable-unsafe-swiftshader', '--use-angle=swiftshader',
];

/**
 * Another Chromium, for tests that need several browser contexts (each with its own
 * storage, like separate people); closed after the tests.
 */
export async function launchBrowser() {
  const b = await chromium.launch({ executablePath: '/usr/bin/chromium', headless: true, args: chromiumArgs });
  extraBrowsers.push(b);
  return b;
}

/** A page in browser context `context` at `path`, collecting errors into `errors`. */
export async function openIn(context, path, errors = []) {
  const page = await context.newPage();
  page.on('pageerror', (e) => errors.push(String(e)));
  page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
  await page.goto(ctx.base + path);
  return page;
}

function freePort() {
  return new Promise((resolve, reject) => {
    const s = net.createServer();
    s.listen(0, '127.0.0.1', () => {
      const { port } = s.address();
      s.close(() => resolve(port));
    });
    s.on('error', reject);
  });
}

before(async () => {
  // USAR_BIN overrides; otherwise the newer of target/release/usar and target/debug/usar.
  const bin = process.env.USAR_BIN ?? ['release', 'debug']
    .map((p) => join(root, 'target', p, 'usar'))
    .filter(existsSync)
    .sort((a, b) => statSync(b).mtimeMs - statSync(a).mtimeMs)[0];
  assert.ok(bin, 'build the usar binary first (cargo build)');
  ctx.bin = bin;
  assert.ok(existsSync(join(root, 'static', 'pkg', 'usar_web_bg.wasm')), 'run scripts/build-web.sh first');
  const port = await freePort();
  // The trial server keeps its session logs in a temporary --data directory and lists
  // its live sessions (--spectate) for the spectator tests.
  ctx.data = mkdtempSync(join(tmpdir(), 'usar-e2e-data-'));
  const args = ['serve', '--port', String(port), '--dir', root, '--data', ctx.data, '--spectate', ...serverArgs];
  server = spawn(bin, args, { stdio: ['ignore', 'pipe', 'inherit'] });
  ctx.base = await new Promise((resolve, reject) => {
    let out = '';
    server.stdout.on('data', (d) => {
      out += d;
      const m = out.match(/http:\/\/127\.0\.0\.1:\d+\//);
      if (m) resolve(m[0]);
    });
    server.on('exit', (c) => reject(new Error(`usar serve exited with ${c}`)));
    setTimeout(() => reject(new Error('usar serve did not print its URL')), 20000);
  });
  profile = mkdtempSync(join(tmpdir(), 'usar-e2e-'));
  // A persistent context is how Playwright takes a fresh --user-data-dir.
  ctx.browser = await chromium.launchPersistentContext(profile, {
    executablePath: '/usr/bin/chromium',
    headless: true,
    acceptDownloads: true,
    viewport: { width: 1200, height: 700 },
    args: chromiumArgs,
  });
  mkdirSync(artifacts, { recursive: true });
});

after(async () => {
  for (const b of extraBrowsers) await b.close().catch(() => {});
  await ctx.browser?.close();
  server?.kill();
  if (profile) rmSync(profile, { recursive: true, force: true });
  if (ctx.data) rmSync(ctx.data, { recursive: true, force: true });
});

export const attr = (page, sel, name) => page.locator(sel).getAttribute(name);
export const step = async (page) => Number(await attr(page, '#status', 'data-step'));

/** A new page that collects page errors and console errors into `errors`. */
export async function openPage(path, errors = []) {
  const page = await ctx.browser.newPage();
  page.on('pageerror', (e) => errors.push(String(e)));
  page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
  await page.goto(ctx.base + path);
  return page;
}

export const phaseIs = (page, phase, timeout = 30000) =>
  page.waitForFunction((p) => document.querySelector('#status')?.dataset.phase === p, phase, { timeout });

/** RGB of the page pixel at CSS (x, y), from a 1×1 screenshot (a minimal PNG decoder). */
export async function pixelAt(page, x, y) {
  const png = await page.screenshot({ clip: { x: Math.floor(x), y: Math.floor(y), width: 1, height: 1 } });
  let off = 8;
  const idat = [];
  let colourType = 2;
  while (off < png.length) {
    const len = png.readUInt32BE(off);
    const type = png.toString('latin1', off + 4, off + 8);
    const data = png.subarray(off + 8, off + 8 + len);
    if (type === 'IHDR') colourType = data[9];
    if (type === 'IDAT') idat.push(data);
    off += 12 + len;
  }
  const raw = inflateSync(Buffer.concat(idat));
  // One scanline: filter byte (any filter of a single pixel leaves it unchanged but Sub/Up/Avg/Paeth
  // with zero neighbours), then RGB or RGBA.
  assert.ok(colourType === 2 || colourType === 6, `PNG colour type ${colourType}`);
  return [raw[1], raw[2], raw[3]];
}
