#!/usr/bin/env node
// Usage: node tools/gltf/screenshot.mjs FILE.glb OUT.png [--size 1200x800]
// Serves this folder plus FILE.glb (as /model.glb) on 127.0.0.1, opens view.html in headless
// Chromium (software WebGL via SwiftShader), waits for document.title === 'ready', saves a PNG.
// Drives Chromium over the DevTools protocol on a pipe, so no npm dependency and no port to race for.
import { spawn } from 'node:child_process';
import { accessSync, constants, existsSync, mkdtempSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import { createServer } from 'node:http';
import { tmpdir } from 'node:os';
import { delimiter, dirname, extname, join, resolve, sep } from 'node:path';
import { fileURLToPath } from 'node:url';

const ROOT = dirname(fileURLToPath(import.meta.url));
const TIMEOUT_MS = 60_000;

function die(msg, code = 1) {
  console.error(`screenshot.mjs: ${msg}`);
  process.exit(code);
}

// --- arguments
const args = process.argv.slice(2);
let width = 1200, height = 800;
const sizeAt = args.indexOf('--size');
if (sizeAt >= 0) {
  const m = /^(\d+)x(\d+)$/.exec(args[sizeAt + 1] || '');
  if (!m) die('--size wants WIDTHxHEIGHT, e.g. 1200x800', 2);
  [width, height] = [Number(m[1]), Number(m[2])];
  args.splice(sizeAt, 2);
}
if (args.length !== 2) die('usage: node tools/gltf/screenshot.mjs FILE.glb OUT.png [--size 1200x800]', 2);
const [glbPath, outPath] = args.map((p) => resolve(p));

let glb;
try {
  glb = readFileSync(glbPath);
} catch (err) {
  die(`cannot read ${glbPath}: ${err.message}`, 2);
}
if (!existsSync(join(ROOT, 'node_modules/three/build/three.module.js'))) {
  die('three is not installed; run: npm ci --prefix tools/gltf', 2);
}

// --- chromium: $CHROMIUM if set, else chromium / chromium-browser on PATH
function findChromium() {
  if (process.env.CHROMIUM) return process.env.CHROMIUM;
  for (const name of ['chromium', 'chromium-browser']) {
    for (const dir of (process.env.PATH || '').split(delimiter)) {
      try {
        accessSync(join(dir, name), constants.X_OK);
        return join(dir, name);
      } catch {}
    }
  }
  return null;
}
const chromiumBin = findChromium();
if (!chromiumBin) die('chromium not found; install it with: apt-get install chromium (or set CHROMIUM=/path/to/chrome)', 2);

// --- static server: this folder, plus the model at /model.glb
const TYPES = { '.html': 'text/html', '.js': 'text/javascript', '.mjs': 'text/javascript', '.json': 'application/json' };
const server = createServer((req, res) => {
  const path = decodeURIComponent(new URL(req.url, 'http://x').pathname);
  if (path === '/model.glb') {
    res.writeHead(200, { 'content-type': 'model/gltf-binary' });
    return res.end(glb);
  }
  const file = resolve(join(ROOT, path));
  if (!file.startsWith(ROOT + sep)) { res.writeHead(403); return res.end(); }
  try {
    const body = readFileSync(file);
    // Module scripts are refused unless served with a JavaScript MIME type.
    res.writeHead(200, { 'content-type': TYPES[extname(file)] || 'application/octet-stream' });
    res.end(body);
  } catch {
    res.writeHead(404);
    res.end();
  }
});
await new Promise((ok) => server.listen(0, '127.0.0.1', ok));
const pageUrl = `http://127.0.0.1:${server.address().port}/view.html`;

// --- chromium
const profile = mkdtempSync(join(tmpdir(), 'gltf-shot-'));
const CHROMIUM_FLAGS = [
  '--headless=new',
  '--no-sandbox', // CI runs as root
  '--disable-gpu-sandbox',
  '--use-angle=swiftshader', // software WebGL: no GPU on CI
  '--enable-unsafe-swiftshader', // newer Chromium refuses SwiftShader WebGL without it
  '--ignore-gpu-blocklist',
  '--disable-dev-shm-usage',
  '--no-first-run',
  '--no-default-browser-check',
  '--disable-extensions',
  '--hide-scrollbars',
  '--mute-audio',
  `--window-size=${width},${height}`,
  `--user-data-dir=${profile}`,
  '--remote-debugging-pipe',
  'about:blank',
];
// fd 3 = commands to Chromium, fd 4 = replies; own process group so a timeout can kill its helpers too.
const chrome = spawn(chromiumBin, CHROMIUM_FLAGS, { stdio: ['ignore', 'ignore', 'pipe', 'pipe', 'pipe'], detached: true });
let chromeStderr = '';
chrome.stderr.on('data', (d) => { chromeStderr = (chromeStderr + d).slice(-20000); });

let finished = false;
function killChrome() {
  try { process.kill(-chrome.pid, 'SIGKILL'); } catch {} // whole group: GPU and renderer helpers too
  rmSync(profile, { recursive: true, force: true });
}
function fail(msg, withStderr = false) {
  if (finished) return;
  finished = true;
  killChrome();
  console.error(`screenshot.mjs: ${msg}`);
  // Chromium's stderr is mostly harmless D-Bus noise in containers; show the rest only when it matters.
  const tail = chromeStderr.split('\n').filter((l) => l.trim() && !/dbus/i.test(l)).slice(-30).join('\n');
  if (withStderr && tail) console.error(`--- chromium stderr (tail):\n${tail}`);
  process.exit(1);
}
const timer = setTimeout(() => fail(`timed out after ${TIMEOUT_MS / 1000} s`, true), TIMEOUT_MS);
chrome.on('error', (err) => fail(`cannot start ${chromiumBin}: ${err.message}`));
chrome.on('exit', (code, sig) => fail(`chromium exited early (code ${code}, signal ${sig})`, true));

// --- minimal CDP client: NUL-terminated JSON messages
let nextId = 1, inbuf = '';
const pending = new Map();
const listeners = [];
chrome.stdio[3].on('error', () => {}); // EPIPE once Chromium is gone; 'exit' reports that
chrome.stdio[4].setEncoding('utf8');
chrome.stdio[4].on('data', (chunk) => {
  inbuf += chunk;
  let end;
  while ((end = inbuf.indexOf('\0')) >= 0) {
    const msg = JSON.parse(inbuf.slice(0, end));
    inbuf = inbuf.slice(end + 1);
    if (msg.id && pending.has(msg.id)) {
      const { ok, no, method } = pending.get(msg.id);
      pending.delete(msg.id);
      msg.error ? no(new Error(`${method}: ${msg.error.message}`)) : ok(msg.result);
    } else if (msg.method) {
      for (const fn of listeners) fn(msg);
    }
  }
});
function send(method, params = {}, sessionId) {
  const id = nextId++;
  chrome.stdio[3].write(JSON.stringify({ id, method, params, sessionId }) + '\0');
  return new Promise((ok, no) => pending.set(id, { ok, no, method }));
}

// Page console errors, uncaught exceptions and failed loads go to stderr.
const pageErrors = [];
listeners.push(({ method, params }) => {
  let line;
  if (method === 'Runtime.consoleAPICalled' && (params.type === 'error' || params.type === 'warning')) {
    line = `console.${params.type}: ` + params.args.map((a) => a.value ?? a.description ?? a.type).join(' ');
  } else if (method === 'Runtime.exceptionThrown') {
    const d = params.exceptionDetails;
    line = `exception: ${d.exception?.description ?? d.text}`;
  } else if (method === 'Log.entryAdded' && params.entry.level === 'error') {
    line = `log: ${params.entry.text}${params.entry.url ? ` (${params.entry.url})` : ''}`;
  }
  if (line) { pageErrors.push(line); console.error(`[page] ${line}`); }
});

try {
  const { targetInfos } = await send('Target.getTargets');
  const page = targetInfos.find((t) => t.type === 'page');
  if (!page) throw new Error('chromium opened no page');
  const { sessionId } = await send('Target.attachToTarget', { targetId: page.targetId, flatten: true });
  const s = (method, params) => send(method, params, sessionId);
  await Promise.all([s('Runtime.enable'), s('Log.enable'), s('Page.enable')]);
  await s('Emulation.setDeviceMetricsOverride', { width, height, deviceScaleFactor: 1, mobile: false });
  await s('Page.navigate', { url: pageUrl });

  let title = '';
  while (title !== 'ready' && !title.startsWith('error')) {
    await new Promise((r) => setTimeout(r, 100));
    // A poll can land mid-navigation (no context yet); just try again, the timeout bounds this.
    const r = await s('Runtime.evaluate', { expression: 'document.title' }).catch(() => null);
    title = r?.result?.value ?? '';
  }
  if (title !== 'ready') throw new Error(`page reported ${title}`);

  const { data } = await s('Page.captureScreenshot', { format: 'png' });
  writeFileSync(outPath, Buffer.from(data, 'base64'));
  finished = true;
  clearTimeout(timer);
  chrome.removeAllListeners('exit');
  // Let Chromium reap its own helpers; kill it only if it dawdles.
  const exited = new Promise((r) => chrome.once('exit', r));
  send('Browser.close').catch(() => {});
  await Promise.race([exited, new Promise((r) => setTimeout(r, 5000))]);
  killChrome();
  server.close();
  console.error(`screenshot.mjs: wrote ${outPath} (${width}x${height})${pageErrors.length ? `, ${pageErrors.length} page error(s) above` : ''}`);
  process.exit(0);
} catch (err) {
  fail(err.message);
}
