// The playground in a real browser: builds web/dist as `trunk build --release` would, without
// trunk (scripts/build-web.sh), serves web/dist on 127.0.0.1, opens it in headless Chromium
// (WebGL2 on SwiftShader), waits for the app to say its rollouts are done, screenshots it
// to target/browser/playground.png and checks that both panels' plots are drawn (pixels of the true and predicted series'
// colours, and of the trivial predictor hold's dashed line, on by default, inside each
// panel's plot area), that each panel reports hold's RMSE, each model's skill and a
// similarity in [0, 1], and that the console shows no error. Then it gives
// the app files the browser's ways (file dialog, drag and drop): a non-model file must
// change nothing and say so, a matching model must be added. Then the bands: it
// drops a two-member ensemble (made by `cargo run -p rlsysid-web --example test_ensemble`
// from the test fixture) and checks that each panel draws its band (pixels of the band's
// on-screen colours inside the plot area, band areas reported) and its numbers (predicted
// and actual error, coverage at 50 % and 90 %), then clicks the bands toggle and checks
// that the band is gone (screenshots playground-bands.png, playground-no-bands.png). A
// bundled ensemble, when there is one, is checked the same way on the first screenshot.
//
// It opens on Hopper's D4RL-like test episodes with the rollout model and the ensemble: the
// time from navigation to the first frame that drew the rollout model's line and the
// ensemble's band in the first panel is measured (performance.now() at the animation frame
// the status first says so), reported against FIRST_FRAME_GOAL_MS and checked against the hang bound FIRST_FRAME_LIMIT_MS. After the other
// checks it clicks the system selector to Walker2d and HalfCheetah and checks that each
// view draws its plots (the truth's and every model's colour, and the ensemble's band, in
// both panels; screenshots playground-walker2d.png, playground-halfcheetah.png).
//
// The page's weight: the server gzips what it sends (as a web server does) and logs every
// response, so the test reports what the first screen transferred (the module, its glue
// and Hopper's files, which the page downloads when it opens the system: no other
// system's may be among them) and what each system switch downloads, with the module's
// size raw and gzip, against the goals FIRST_SCREEN_GOAL_BYTES and MODULE_GOAL_BYTES
// (reported, not enforced), and the machine's load average beside the first-frame time.
//
// The body views: after a click on the timeline (at row 0 every ghost lies on the truth)
// each panel's view must show the true body's fill, its skeleton and the models' ghosts
// (screenshot playground-body.png). The simulator view: the "Simulator" switch shows the
// medium policy driving the rollout model beside its real run; the real body and the
// model's ghost must be drawn, the returns and lengths reported, and Play must move the
// row on (screenshot playground-simulator.png).
//
//   node tests/browser/run.mjs [--no-build] [--no-files] [--no-bands] [--no-systems] [--no-simulator] [--no-bench] [--keep-open]
//
// After the checks it reloads the page with `?bench=7`, which times the core's rollout of
// each bundled model at h = 50 and 500 in wasm (best and median of 7).
//
// Exits non-zero on any failure. Writes target/browser/result.json with the timings.

import { spawnSync } from 'node:child_process';
import fs from 'node:fs';
import http from 'node:http';
import os from 'node:os';
import path from 'node:path';
import zlib from 'node:zlib';
import { fileURLToPath } from 'node:url';

import { chromium } from 'playwright-core';
import pngjs from 'pngjs';

const { PNG } = pngjs;
const here = path.dirname(fileURLToPath(import.meta.url));
const root = path.resolve(here, '../..');
const web = path.join(root, 'web');
const dist = path.join(web, 'dist');
const outDir = path.join(root, 'target', 'browser');
const args = new Set(process.argv.slice(2));
const chromiumPath = process.env.CHROMIUM ?? '/usr/bin/chromium';
const VIEWPORT = { width: 1600, height: 1000 };
const READY_TIMEOUT_MS = 120_000;
// Pixels of a series' colour a panel must show to count as drawn.
const MIN_PIXELS = 40;
// Pixels of a band's on-screen colours a panel must show to count as drawn, and the
// fraction of them that may remain once the toggle is off (the antialiased fringe of the
// ensemble's own line passes through the same dark shades).
const MIN_BAND_PIXELS = 300;
const MAX_BAND_LEFT = 0.2;
// How close a pixel must be to a band's computed on-screen colour (the blend is rounded
// once per channel by the rasteriser).
const BAND_TOL = 10;
// From navigation to the first frame with Hopper's rollout model and a band drawn: the
// goal (1.5 s on an idle machine) is reported with the machine's load average, not
// enforced, since the load moves it (3.7 s measured while two builds shared 2 cores); the
// test fails only past the bound that means the page hangs rather than is slow.
const FIRST_FRAME_GOAL_MS = 1500;
// The page's weight, goals reported (not enforced: they are the issue's targets): what the
// first screen transfers (gzip, as a server sends it), and the module uncompressed.
const FIRST_SCREEN_GOAL_BYTES = 4e6;
const MODULE_GOAL_BYTES = 8e6;
const FIRST_FRAME_LIMIT_MS = 20000;
// While the episode plays: frames per second, the goal reported (not enforced: the test's
// Chromium renders in software, SwiftShader, whose frame time is most of the frame), over
// this long. The Forecasts view on Walker2d's 1 000-step episode with SAC, SL, ROLLOUT and
// the 5-member ensemble; the simulator view on Hopper.
const ANIMATION_GOAL_FPS = 30;
const ANIMATION_MS = 3000;

const failures = [];
const fail = (m) => {
  failures.push(m);
  console.error(`FAIL: ${m}`);
};

// Frames the app painted per second over `ms` while it plays (its own frame counter, which
// counts painted passes), and the rows its clock showed at the start and the end (`view`:
// 'forecasts' the panels' clock, 'simulator' the simulator's).
const animation = async (page, ms, view) =>
  page.evaluate(
    async ([ms, view]) => {
      const row = (s) => (view === 'simulator' ? s.simulator.run?.row : s.playback.row);
      const s0 = JSON.parse(window.rlsysidStatus);
      const t0 = performance.now();
      await new Promise((ok) => setTimeout(ok, ms));
      const s1 = JSON.parse(window.rlsysidStatus);
      const seconds = (performance.now() - t0) / 1000;
      return { fps: Math.round((10 * (s1.frames - s0.frames)) / seconds) / 10, frames: s1.frames - s0.frames, seconds: Math.round(100 * seconds) / 100, rows: [row(s0), row(s1)] };
    },
    [ms, view],
  );

// 1. Build: what `trunk build --release` of web/ makes, without trunk (scripts/build-web.sh:
// cargo, the wasm-bindgen CLI, web/index.html with trunk's loader and preloads).
if (!args.has('--no-build')) {
  const t = Date.now();
  console.log('browser test: scripts/build-web.sh (web/dist, as trunk build --release makes it)');
  const r = spawnSync('bash', [path.join(root, 'scripts', 'build-web.sh')], { cwd: root, stdio: 'inherit' });
  if (r.status !== 0) {
    console.error(`scripts/build-web.sh failed (${r.error ?? `exit ${r.status}`})`);
    process.exit(1);
  }
  console.log(`browser test: built in ${((Date.now() - t) / 1000).toFixed(1)} s`);
}
const wasmFiles = fs.existsSync(dist) ? fs.readdirSync(dist).filter((f) => f.endsWith('.wasm')) : [];
if (wasmFiles.length !== 1) {
  console.error(`expected one .wasm in ${dist}, found ${wasmFiles.length}: run without --no-build`);
  process.exit(1);
}
const wasmBytes = fs.statSync(path.join(dist, wasmFiles[0])).size;

// 1b. The test ensemble (two members of the fixture's system), made by the core's own
// writer so that it always is the current file format.
const ensemblePath = path.join(outDir, 'test-ensemble.safetensors');
if (!args.has('--no-bands')) {
  fs.mkdirSync(outDir, { recursive: true });
  // scripts/test.sh names the example it has just built with the native tests
  // (RLSYSID_TEST_ENSEMBLE_BIN), so that CI does not build the web crate a second time with
  // other features; run alone, this builds it.
  const prebuilt = process.env.RLSYSID_TEST_ENSEMBLE_BIN;
  const r = prebuilt
    ? spawnSync(prebuilt, [ensemblePath], { cwd: root, stdio: 'inherit' })
    : spawnSync('cargo', ['run', '--quiet', '-p', 'rlsysid-web', '--no-default-features', '--example', 'test_ensemble', '--', ensemblePath], {
        cwd: root,
        stdio: 'inherit',
      });
  if (r.status !== 0) {
    console.error(`making the test ensemble failed (${r.error ?? `exit ${r.status}`})`);
    process.exit(1);
  }
}

// 2. Serve web/dist at /, gzip-compressed where the browser accepts it (as a web server
// sends a page), and log every response: its path, its size on disk and the bytes sent,
// and when it ended (ms since the server started), so that the test can say what the first
// screen transferred.
const types = {
  '.html': 'text/html; charset=utf-8',
  '.js': 'text/javascript; charset=utf-8',
  '.wasm': 'application/wasm',
  '.css': 'text/css',
  '.png': 'image/png',
  '.json': 'application/json',
};
const served = [];
const gzipped = new Map();
const gzipOf = (file) => {
  const key = `${file}:${fs.statSync(file).mtimeMs}`;
  if (!gzipped.has(key)) gzipped.set(key, zlib.gzipSync(fs.readFileSync(file), { level: 6 }));
  return gzipped.get(key);
};
const serverStart = performance.now();
const server = http.createServer((req, res) => {
  const url = new URL(req.url, 'http://127.0.0.1');
  let p = path.normalize(decodeURIComponent(url.pathname)).replace(/^(\.\.[/\\])+/, '');
  if (p === '/' || p === '') p = '/index.html';
  const file = path.join(dist, p);
  if (!file.startsWith(dist) || !fs.existsSync(file) || !fs.statSync(file).isFile()) {
    res.writeHead(404).end('not found');
    return;
  }
  const raw = fs.statSync(file).size;
  const gzip = /\bgzip\b/.test(req.headers['accept-encoding'] ?? '');
  const body = gzip ? gzipOf(file) : fs.readFileSync(file);
  res.writeHead(200, {
    'content-type': types[path.extname(file)] ?? 'application/octet-stream',
    'cache-control': 'no-store',
    'content-length': body.length,
    ...(gzip ? { 'content-encoding': 'gzip' } : {}),
  });
  res.end(body, () => served.push({ path: p, raw_bytes: raw, sent_bytes: body.length, gzip, ended_ms: Math.round(performance.now() - serverStart) }));
});
// What a list of responses transferred: bytes sent (gzip) and on disk, in all and per file.
const transferred = (rows) => ({
  requests: rows.length,
  sent_bytes: rows.reduce((a, r) => a + r.sent_bytes, 0),
  raw_bytes: rows.reduce((a, r) => a + r.raw_bytes, 0),
  files: rows.map(({ path: p, raw_bytes, sent_bytes }) => ({ path: p, raw_bytes, sent_bytes })),
});
// every file compressed before the page asks (a server keeps its .gz files ready): a gzip
// made on the first request would stall the page by its time (the module: ≈ 0.3 s)
for (const top of [dist, ...fs.readdirSync(dist, { recursive: true }).map((f) => path.join(dist, f))])
  if (fs.statSync(top).isFile()) gzipOf(top);
await new Promise((ok) => server.listen(0, '127.0.0.1', ok));
const base = `http://127.0.0.1:${server.address().port}/`;

// 3. Chromium (the page renders with WebGL2: eframe's glow renderer; SwiftShader here).
const userDataDir = fs.mkdtempSync(path.join(os.tmpdir(), 'rlsysid-chromium-'));
const context = await chromium.launchPersistentContext(userDataDir, {
  executablePath: chromiumPath,
  headless: true,
  viewport: VIEWPORT,
  deviceScaleFactor: 1,
  args: [
    '--no-sandbox',
    '--disable-gpu',
    '--enable-unsafe-swiftshader',
    '--disable-quic',
    '--no-first-run',
    '--disable-background-networking',
    '--disable-component-update',
    '--disable-sync',
  ],
});
let exitCode = 0;
try {
  const page = context.pages()[0] ?? (await context.newPage());
  const consoleLines = [];
  const errors = [];
  page.on('console', (m) => {
    const line = `[${m.type()}] ${m.text()}`;
    consoleLines.push(line);
    if (m.type() === 'error') errors.push(line);
  });
  page.on('pageerror', (e) => errors.push(`[pageerror] ${e.message}`));
  page.on('requestfailed', (r) => errors.push(`[requestfailed] ${r.url()} ${r.failure()?.errorText}`));

  // 4. Load and wait for the app's signal.
  const loadBefore = os.loadavg();
  let firstScreen = null;
  const t0 = Date.now();
  await page.goto(base, { waitUntil: 'load' });
  const loadMs = Date.now() - t0;
  // The first frame whose status says the first panel drew D4RL-like Hopper with the
  // rollout model done and an ensemble's band: performance.now() (ms since navigation) at
  // the animation frame that first sees it (the status is published after the frame drew).
  const firstBandFrame = { ms: null, both_panels_ms: null, episode: null };
  try {
    const seen = (both) => {
      const raw = window.rlsysidStatus;
      if (!raw) return false;
      const s = JSON.parse(raw);
      const drew = (p) =>
        p.rect && p.band_areas > 0 && p.runs.some((r) => r.label === 'ROLLOUT' && r.done) && p.runs.some((r) => r.band && r.done);
      const ok = s.system === 'Hopper' && (s.episode?.name ?? '').startsWith('hopper-mixed-test') && (both ? s.panels.every(drew) : drew(s.panels[0]));
      return ok ? { ms: performance.now(), episode: s.episode } : false;
    };
    const first = await (await page.waitForFunction(seen, false, { timeout: READY_TIMEOUT_MS, polling: 'raf' })).jsonValue();
    // what was transferred for it: every response ended by now
    firstScreen = transferred(served.slice());
    firstBandFrame.ms = Math.round(first.ms);
    firstBandFrame.episode = first.episode;
    const both = await (await page.waitForFunction(seen, true, { timeout: READY_TIMEOUT_MS, polling: 'raf' })).jsonValue();
    firstBandFrame.both_panels_ms = Math.round(both.ms);
    console.log(
      `browser test: first Hopper frame with the rollout model and a band ${firstBandFrame.ms} ms after navigation ` +
        `(both panels ${firstBandFrame.both_panels_ms} ms; episode ${first.episode?.name}, ${first.episode?.len} steps; goal ${FIRST_FRAME_GOAL_MS} ms: ${firstBandFrame.ms <= FIRST_FRAME_GOAL_MS ? 'met' : 'missed'})`,
    );
    console.log(
      `browser test: the first screen transferred ${(firstScreen.sent_bytes / 1e6).toFixed(2)} MB gzip ` +
        `(${(firstScreen.raw_bytes / 1e6).toFixed(2)} MB uncompressed, ${firstScreen.requests} requests; goal ${FIRST_SCREEN_GOAL_BYTES / 1e6} MB: ` +
        `${firstScreen.sent_bytes <= FIRST_SCREEN_GOAL_BYTES ? 'met' : 'missed'}); load average before it ${loadBefore.map((x) => x.toFixed(2)).join(' ')}, after ${os.loadavg().map((x) => x.toFixed(2)).join(' ')} on ${os.cpus().length} cores`,
    );
    for (const f of firstScreen.files) console.log(`    ${f.path}: ${(f.sent_bytes / 1e6).toFixed(3)} MB sent, ${(f.raw_bytes / 1e6).toFixed(3)} MB on disk`);
    const others = firstScreen.files.filter((f) => f.path.startsWith('/assets/') && !f.path.startsWith('/assets/hopper-'));
    if (others.length) fail(`the first screen downloaded other systems' files: ${others.map((f) => f.path).join(', ')}`);
    if (firstBandFrame.ms > FIRST_FRAME_LIMIT_MS)
      fail(`the first Hopper frame with the rollout model and a band came ${firstBandFrame.ms} ms after navigation (limit ${FIRST_FRAME_LIMIT_MS} ms)`);
  } catch (e) {
    fail(`no frame showed D4RL-like Hopper with the rollout model and a band (${e.message.split('\n')[0]})`);
  }
  let status;
  try {
    await page.waitForFunction(() => window.rlsysidStatus && JSON.parse(window.rlsysidStatus).ready, null, {
      timeout: READY_TIMEOUT_MS,
      polling: 100,
    });
    status = JSON.parse(await page.evaluate(() => window.rlsysidStatus));
  } catch (e) {
    fail(`the app did not signal "ready" within ${READY_TIMEOUT_MS / 1000} s (${e.message.split('\n')[0]})`);
  }
  const wallReadyMs = Date.now() - t0;
  const timing = await page.evaluate(() => ({
    appStartPageMs: window.rlsysidAppStartAt ?? null,
    firstPlotPageMs: window.rlsysidFirstPlotAt ?? null,
    readyPageMs: window.rlsysidReadyAt ?? null,
    title: document.title,
  }));
  // Let a few more frames draw the finished plots.
  await page.waitForTimeout(800);
  if (status) status = JSON.parse(await page.evaluate(() => window.rlsysidStatus));

  // The trivial predictors beside the models: hold and constant velocity, on the episode
  // and over the file (Hopper has one velocity per position, so constvel runs).
  const scored = status
    ? await page
        .waitForFunction(() => JSON.parse(window.rlsysidStatus).panels.every((p) => p.file_scores?.done), null, { timeout: READY_TIMEOUT_MS, polling: 200 })
        .then(async () => JSON.parse(await page.evaluate(() => window.rlsysidStatus)))
        .catch((e) => fail(`the scores over the file did not finish (${e.message.split('\n')[0]})`))
    : null;
  for (const [i, p] of (scored?.panels ?? []).entries()) {
    if (!(p.constvel?.rmse > 0)) fail(`panel ${i + 1}: no constvel row (${JSON.stringify(p.constvel)})`);
    if (!(p.file_scores?.constvel?.rmse > 0)) fail(`panel ${i + 1}: no constvel over the file (${JSON.stringify(p.file_scores?.constvel)})`);
  }

  // 5. Screenshot.
  fs.mkdirSync(outDir, { recursive: true });
  const shotPath = path.join(outDir, 'playground.png');
  await page.screenshot({ path: shotPath });

  // 6. Plots drawn? Count pixels near each series' colour inside each panel's plot area.
  const readPng = (file) => PNG.sync.read(fs.readFileSync(file));
  const near = (png, x, y, c, tol) => {
    const i = (y * png.width + x) * 4;
    return Math.abs(png.data[i] - c[0]) <= tol && Math.abs(png.data[i + 1] - c[1]) <= tol && Math.abs(png.data[i + 2] - c[2]) <= tol;
  };
  // pixels inside `rect` near any of the colours `cs`
  const countIn = (png, rect, cs, tol) => {
    const [x0, y0, x1, y1] = rect.map(Math.round);
    let n = 0;
    for (let y = Math.max(0, y0); y < Math.min(png.height, y1); y++)
      for (let x = Math.max(0, x0); x < Math.min(png.width, x1); x++) if (cs.some((c) => near(png, x, y, c, tol))) n++;
    return n;
  };
  const png = readPng(shotPath);
  const count = (rect, c, tol = 30) => countIn(png, rect, [c], tol);
  // Per panel: the pixels of its ensembles' band colours (either level's on-screen colour;
  // ensembles share a colour, so the count is the panel's, not one run's) in the plot area,
  // the band areas drawn, and each ensemble's numbers.
  const bandPixels = (shot, st) =>
    st.panels
      .map((p, i) => ({ p, i, runs: p.runs.filter((r) => r.band) }))
      .filter(({ runs }) => runs.length > 0)
      .map(({ p, i, runs }) => ({
        panel: i + 1,
        horizon: p.horizon,
        plots: p.plots,
        band_areas: p.band_areas,
        pixels: p.rect ? countIn(shot, p.rect, runs.flatMap((r) => r.band.colours_on_screen.map((c) => c.slice(0, 3))), BAND_TOL) : 0,
        ensembles: runs.map((r) => ({
          label: r.label,
          members: r.band.members,
          spread_scale: r.band.spread_scale,
          predicted_error: r.band.predicted_error,
          actual_error: r.band.actual_error,
          coverage: r.band.coverage,
          error_correlation: r.band.error_correlation,
        })),
      }));
  // The bands drawn (two levels per plot and ensemble) and their numbers shown.
  const checkBandsDrawn = (rows, st, when) => {
    for (const b of rows) {
      const where = `${when}: panel ${b.panel} (h = ${b.horizon})`;
      const want = 2 * b.plots * b.ensembles.length;
      if (b.band_areas !== want) fail(`${where}: ${b.band_areas} band areas drawn, expected ${want} (2 levels × ${b.plots} plots × ${b.ensembles.length} ensembles)`);
      if (b.pixels < MIN_BAND_PIXELS) fail(`${where}: only ${b.pixels} pixels of the band colours in the plot area`);
      for (const e of b.ensembles) {
        if (!(e.predicted_error > 0) || !(e.actual_error > 0)) fail(`${where} ${e.label}: predicted/actual error ${e.predicted_error}/${e.actual_error}`);
        if (e.coverage.length !== 2 || !e.coverage.every((c) => c >= 0 && c <= 1)) fail(`${where} ${e.label}: coverage ${e.coverage}`);
      }
    }
    if (!st.show_bands) fail(`${when}: the bands are off`);
  };

  const pixels = [];
  // The body views: the true body's fill, its white skeleton and the models' ghosts (each
  // run's ghost colour over the view's background or over the true body) inside each
  // panel's body view.
  const BODY_TOL = 12;
  const bodyPixels = (shot, body, trueBody, trueColour, ghostColours) =>
    body?.rect
      ? {
          true_body: countIn(shot, body.rect, [trueBody.slice(0, 3)], BODY_TOL),
          skeleton: countIn(shot, body.rect, [trueColour.slice(0, 3)], 30),
          ghosts: ghostColours.length ? countIn(shot, body.rect, ghostColours.map((c) => c.slice(0, 3)), BODY_TOL) : 0,
        }
      : null;
  // The simulator view as it is on screen: a screenshot, the real body's and the model
  // ghost's pixels in its body view (failing where they are missing), and the run's numbers.
  const simulatorShot = async (file, where) => {
    const st = JSON.parse(await page.evaluate(() => window.rlsysidStatus));
    const shot = path.join(outDir, file);
    await page.screenshot({ path: shot });
    const run = st.simulator.run;
    const b = run ? bodyPixels(readPng(shot), st.simulator.body, st.true_body_colour, st.true_colour, run.ghost_on_screen) : null;
    if (!b) fail(`${where}: no body view`);
    else {
      if (b.true_body < MIN_PIXELS) fail(`${where}: only ${b.true_body} pixels of the real body's colour`);
      if (b.ghosts < MIN_PIXELS) fail(`${where}: only ${b.ghosts} pixels of the model's ghost`);
    }
    if (run?.error) fail(`${where}: ${run.error}`);
    const keep = ['level', 'model', 'recorded', 'real_return', 'real_len', 'model_return', 'model_len', 'leaves_at', 'terminated'];
    return { screenshot: path.relative(root, shot), run: run && Object.fromEntries(keep.map((k) => [k, run[k]])), pixels: b };
  };
  const bodies = [];
  if (status) {
    // at row 0 every prediction starts from the truth and the ghosts lie on it, blended
    // together: click the timeline near 40 % of the episode, 35 rows after one of the first
    // panel's resets (its predictions have drifted off the truth there), and look at the
    // bodies there
    try {
      const [x0, y0, x1, y1] = status.playback.timeline;
      const len = status.episode.len;
      const h = status.panels[0].horizon;
      const row = Math.min(len - 1, h * Math.floor((0.4 * len) / h) + Math.round(0.7 * h));
      const [cx, cy] = [x0 + (row / Math.max(1, len - 1)) * (x1 - x0), (y0 + y1) / 2];
      let moved = false;
      for (let attempt = 1; attempt <= 3 && !moved; attempt++) {
        await page.mouse.move(cx, cy);
        await page.waitForTimeout(300);
        await page.mouse.click(cx, cy);
        moved = await page
          .waitForFunction(() => JSON.parse(window.rlsysidStatus).playback.row > 0, null, { timeout: 10_000, polling: 100 })
          .then(() => true)
          .catch(() => false);
      }
      if (!moved) throw new Error('clicking the timeline did not move the time');
      await page.waitForTimeout(800);
      const st = JSON.parse(await page.evaluate(() => window.rlsysidStatus));
      const shot = path.join(outDir, 'playground-body.png');
      await page.screenshot({ path: shot });
      const bpng = readPng(shot);
      st.panels.forEach((p, i) => {
        const where = `panel ${i + 1} body view at row ${p.body.row}`;
        const b = bodyPixels(bpng, p.body, st.true_body_colour, st.true_colour, p.runs.flatMap((r) => r.ghost_on_screen));
        bodies.push({ panel: i + 1, row: p.body.row, ghosts_drawn: p.body.ghosts, pixels: b });
        if (!b) return fail(`${where}: not drawn`);
        if (b.true_body < MIN_PIXELS) fail(`${where}: only ${b.true_body} pixels of the true body's colour`);
        if (b.skeleton < 10) fail(`${where}: only ${b.skeleton} pixels of the skeleton's colour`);
        if (p.body.ghosts !== p.runs.length) fail(`${where}: ${p.body.ghosts} ghosts drawn for ${p.runs.length} models`);
        if (b.ghosts < MIN_PIXELS) fail(`${where}: only ${b.ghosts} pixels of the ghosts' colours`);
      });
    } catch (e) {
      fail(`body views: ${e.message.split('\n')[0]}`);
    }
  }

  // 7. Files from the user, the browser's own ways: a file that is not a model or episode
  // file, by the file dialog and by drag and drop, changes nothing and says so; a Hopper
  // model dropped on the page is added as a third model.
  const interactions = [];
  if (status && !args.has('--no-files')) {
    const getStatus = async () => JSON.parse(await page.evaluate(() => window.rlsysidStatus));
    const rmses = (st) => JSON.stringify(st.panels.map((p) => p.runs.map((r) => [r.label, r.rmse])));
    const waitMessage = async (needle) => {
      await page.waitForFunction((n) => (JSON.parse(window.rlsysidStatus).message ?? '').includes(n), needle, { timeout: 30_000, polling: 100 });
      return getStatus();
    };
    const before = await getStatus();
    const junk = Buffer.from('these are notes, not a model\n');
    // (a) the file dialog
    try {
      const [x0, y0, x1, y1] = before.open_button;
      const [cx, cy] = [(x0 + x1) / 2, (y0 + y1) / 2];
      // egui sees the click on its next frame, which on a loaded 2-core machine with a
      // software rasteriser can take seconds: hover first, then click, and retry.
      let chooser = null;
      for (let attempt = 1; attempt <= 2 && !chooser; attempt++) {
        await page.mouse.move(cx, cy);
        await page.waitForTimeout(300);
        [chooser] = await Promise.all([
          page.waitForEvent("filechooser", { timeout: 15_000 }).catch((e) => {
            if (attempt === 2) throw e;
            return null;
          }),
          page.mouse.click(cx, cy),
        ]);
      }
      await chooser.setFiles({ name: 'notes.txt', mimeType: 'text/plain', buffer: junk });
      const st = await waitMessage('notes.txt');
      const ok = st.message_is_error && st.message.includes('nothing changed') && rmses(st) === rmses(before) && st.generation === before.generation;
      interactions.push({ what: 'file dialog: notes.txt', ok, message: st.message });
      if (!ok) fail(`file dialog with a non-model file: expected an error and no change, got "${st.message}"`);
    } catch (e) {
      // Not fatal: headless Chromium here does not always open the chooser for a click that
      // egui turns into input.click() on a later animation frame (seen flaky on 2 loaded
      // cores). The same refusal path is checked by drag and drop below and by the state
      // tests; the result records that the dialog was not exercised.
      interactions.push({ what: 'file dialog: notes.txt', ok: null, message: `not exercised: ${e.message.split('\n')[0]}` });
      console.log(`  warning: file dialog not exercised (${e.message.split('\n')[0]})`);
    }
    // (b) drag and drop
    const drop = async (name, bytes) => {
      const dt = await page.evaluateHandle(({ name, data }) => {
        const dt = new DataTransfer();
        dt.items.add(new File([Uint8Array.from(atob(data), (c) => c.charCodeAt(0))], name));
        return dt;
      }, { name, data: bytes.toString('base64') });
      await page.dispatchEvent('#the_canvas_id', 'drop', { dataTransfer: dt });
    };
    try {
      await drop('junk.bin', Buffer.alloc(64, 0xff));
      const st = await waitMessage('junk.bin');
      const ok = st.message_is_error && rmses(st) === rmses(before) && st.generation === before.generation;
      interactions.push({ what: 'drop: junk.bin', ok, message: st.message });
      if (!ok) fail(`dropping a non-model file: expected an error and no change, got "${st.message}"`);
      await drop('fixture-model.safetensors', fs.readFileSync(path.join(root, 'tests/fixtures/fixture-model.safetensors')));
      const st2 = await waitMessage('fixture-model.safetensors');
      await page.waitForFunction(() => JSON.parse(window.rlsysidStatus).ready, null, { timeout: READY_TIMEOUT_MS, polling: 100 });
      const st3 = await getStatus();
      const n = before.panels[0].runs.length + 1;
      const ok2 = !st2.message_is_error && st3.panels.every((p) => p.runs.length === n && p.runs.every((r) => r.done));
      interactions.push({ what: 'drop: fixture-model.safetensors', ok: ok2, message: st2.message });
      if (!ok2) fail(`dropping a matching model: expected ${n} rollouts per panel, got "${st2.message}"`);
    } catch (e) {
      fail(`drag and drop: ${e.message.split('\n')[0]}`);
    }
  }

  // 7b. The bands: a bundled ensemble's on the first screenshot; then a
  // two-member ensemble dropped on the page, drawn in both panels, then toggled off.
  const bands = { bundled: null, dropped: null, toggled_off: null };
  if (status && !args.has('--no-bands')) {
    const getStatus = async () => JSON.parse(await page.evaluate(() => window.rlsysidStatus));
    const first = bandPixels(png, status);
    if (first.length > 0) {
      bands.bundled = first;
      checkBandsDrawn(first, status, 'bundled ensemble');
    }
    try {
      const dt = await page.evaluateHandle(({ name, data }) => {
        const dt = new DataTransfer();
        dt.items.add(new File([Uint8Array.from(atob(data), (c) => c.charCodeAt(0))], name));
        return dt;
      }, { name: 'test-ensemble.safetensors', data: fs.readFileSync(ensemblePath).toString('base64') });
      await page.dispatchEvent('#the_canvas_id', 'drop', { dataTransfer: dt });
      await page.waitForFunction(() => (JSON.parse(window.rlsysidStatus).message ?? '').includes('test-ensemble.safetensors'), null, { timeout: 30_000, polling: 100 });
      const msg = (await getStatus()).message;
      await page.waitForFunction(() => JSON.parse(window.rlsysidStatus).ready, null, { timeout: READY_TIMEOUT_MS, polling: 100 });
      await page.waitForTimeout(800);
      const on = await getStatus();
      const onShot = path.join(outDir, 'playground-bands.png');
      await page.screenshot({ path: onShot });
      bands.dropped = bandPixels(readPng(onShot), on);
      const dropped = bands.dropped.filter((b) => b.ensembles.some((e) => e.label.includes('×2') && e.members === 2));
      if (dropped.length !== 2) fail(`the dropped ensemble has no band in both panels ("${msg}")`);
      checkBandsDrawn(bands.dropped, on, 'dropped ensemble');
      // the toggle: hover, click, and retry (egui sees the click on a later frame)
      const [x0, y0, x1, y1] = on.bands_toggle;
      const [cx, cy] = [x0 + 9, (y0 + y1) / 2];
      let off = null;
      for (let attempt = 1; attempt <= 3 && !off; attempt++) {
        await page.mouse.move(cx, cy);
        await page.waitForTimeout(300);
        await page.mouse.click(cx, cy);
        off = await page
          .waitForFunction(() => JSON.parse(window.rlsysidStatus).show_bands === false, null, { timeout: 10_000, polling: 100 })
          .then(() => true)
          .catch(() => null);
      }
      if (!off) throw new Error('clicking the bands toggle did not turn the bands off');
      await page.waitForTimeout(800);
      const offStatus = await getStatus();
      const offShot = path.join(outDir, 'playground-no-bands.png');
      await page.screenshot({ path: offShot });
      bands.toggled_off = bandPixels(readPng(offShot), offStatus);
      for (const b of bands.toggled_off) {
        const was = bands.dropped.find((x) => x.panel === b.panel);
        const where = `toggled off: panel ${b.panel} (h = ${b.horizon})`;
        if (b.band_areas !== 0) fail(`${where}: ${b.band_areas} band areas still drawn`);
        if (was && b.pixels > MAX_BAND_LEFT * was.pixels) fail(`${where}: ${b.pixels} band pixels left of ${was.pixels}`);
        if (!b.ensembles.every((e) => e.predicted_error > 0)) fail(`${where}: the bands' numbers are gone with them`);
      }
      if (bands.toggled_off.length !== bands.dropped.length) fail('toggling the bands off dropped ensembles from the status');
      if (offStatus.generation !== on.generation) fail('toggling the bands recomputed the rollouts');
    } catch (e) {
      fail(`bands: ${e.message.split('\n')[0]}`);
    }
  }

  // 7b'. The simulator view (Hopper): the medium policy drives the rollout model from the
  // start of its real MuJoCo run; the real body and the model's ghost drawn, the numbers
  // reported, the clock moving it; then back to the forecasts.
  let simulator = null;
  if (status && !args.has('--no-simulator')) {
    const getStatus = async () => JSON.parse(await page.evaluate(() => window.rlsysidStatus));
    const clickOn = async (rect, done, arg) => {
      const [cx, cy] = [(rect[0] + rect[2]) / 2, (rect[1] + rect[3]) / 2];
      for (let attempt = 1; attempt <= 3; attempt++) {
        await page.mouse.move(cx, cy);
        await page.waitForTimeout(300);
        await page.mouse.click(cx, cy);
        const ok = await page.waitForFunction(done, arg, { timeout: 10_000, polling: 100 }).then(() => true).catch(() => false);
        if (ok) return true;
      }
      return false;
    };
    try {
      const st0 = await getStatus();
      if (st0.view_buttons.length !== 2) throw new Error(`${st0.view_buttons.length} view buttons`);
      const t = Date.now();
      const on = await clickOn(st0.view_buttons[1], () => {
        const s = JSON.parse(window.rlsysidStatus);
        return s.view === 'Simulator' && s.simulator.drawn && s.simulator.run?.done;
      });
      if (!on) throw new Error('clicking "Simulator" did not show a finished simulation');
      await page.waitForTimeout(800);
      const st = await getStatus();
      const shot = path.join(outDir, 'playground-simulator.png');
      await page.screenshot({ path: shot });
      const run = st.simulator.run;
      const b = bodyPixels(readPng(shot), st.simulator.body, st.true_body_colour, st.true_colour, run.ghost_on_screen);
      simulator = { ms_to_done: Date.now() - t, policies: st.simulator.policies, models: st.simulator.models, run, body: st.simulator.body, pixels: b };
      if (!b) fail('simulator: no body view');
      else {
        if (b.true_body < MIN_PIXELS) fail(`simulator: only ${b.true_body} pixels of the real body's colour`);
        if (b.ghosts < MIN_PIXELS) fail(`simulator: only ${b.ghosts} pixels of the model's ghost`);
      }
      if (run.level !== 'medium' || run.model !== 'ROLLOUT') fail(`simulator: opened on ${run.level} in ${run.model}, expected medium in ROLLOUT`);
      if (!(Number.isFinite(run.real_return) && Number.isFinite(run.model_return) && run.real_len > 0 && run.model_len > 0))
        fail(`simulator: returns ${run.real_return} / ${run.model_return}, lengths ${run.real_len} / ${run.model_len}`);
      if (run.error) fail(`simulator: ${run.error}`);
      // play: the row moves on
      const moved = await clickOn(st.simulator.play_button, (r0) => {
        const s = JSON.parse(window.rlsysidStatus).simulator.run;
        return s.playing && s.row > r0;
      }, run.row);
      if (!moved) fail('simulator: Play did not move the row on');
      else {
        // a moment later, once the model has left the real run (Hopper medium: step 126),
        // the two bodies apart: the picture the README shows
        await page.waitForTimeout(3000);
        const playing = path.join(outDir, 'playground-simulator-playing.png');
        await page.screenshot({ path: playing });
        simulator.playing_row = JSON.parse(await page.evaluate(() => window.rlsysidStatus)).simulator.run.row;
        simulator.playing_screenshot = path.relative(root, playing);
        simulator.animation = await animation(page, ANIMATION_MS, 'simulator');
        const a = simulator.animation;
        console.log(`browser test: the simulator view playing (Hopper, ${run.level} in ${run.model}): ${a.fps} frames a second (${a.frames} in ${a.seconds} s, rows ${a.rows.join(' to ')}; goal ${ANIMATION_GOAL_FPS}: ${a.fps >= ANIMATION_GOAL_FPS ? 'met' : 'missed'})`);
        if (a.frames === 0) fail('simulator: no frame painted while playing');
      }
      // the policy trained offline inside the models, beside its own real MuJoCo run
      const stp = await getStatus();
      const k = stp.simulator.policies.indexOf('offline');
      if (k < 0) fail(`simulator: no offline policy listed (${stp.simulator.policies.join(', ')})`);
      else {
        const on = await clickOn(stp.simulator.policy_buttons[k], () => {
          const r = JSON.parse(window.rlsysidStatus).simulator.run;
          return r?.level === 'offline' && r.done;
        });
        if (!on) fail('simulator: clicking "offline" did not simulate the offline-trained policy');
        else {
          await page.waitForTimeout(800);
          simulator.offline = await simulatorShot('playground-simulator-offline.png', 'simulator, offline policy');
          const r = simulator.offline.run;
          if (!r.recorded || !(r.real_len > 0)) fail(`simulator: the offline policy has no real run beside the model's (${JSON.stringify(r)})`);
        }
      }
      const back = await clickOn(st.view_buttons[0], () => JSON.parse(window.rlsysidStatus).view === 'Forecasts');
      if (!back) fail('clicking "Forecasts" did not go back to the panels');
    } catch (e) {
      fail(`simulator view: ${e.message.split('\n')[0]}`);
    }
  }

  // 7c. The system selector: Walker2d and HalfCheetah, each its own episodes and models,
  // drawn in both panels (the truth's and each model's colour, the ensemble's band).
  const systems = [];
  if (status && !args.has('--no-systems')) {
    const getStatus = async () => JSON.parse(await page.evaluate(() => window.rlsysidStatus));
    // hover, click, and retry until `done` holds (egui sees a click on a later frame)
    const clickUntil = async (rect, done, arg) => {
      const [x0, y0, x1, y1] = rect;
      const [cx, cy] = [(x0 + x1) / 2, (y0 + y1) / 2];
      for (let attempt = 1; attempt <= 3; attempt++) {
        await page.mouse.move(cx, cy);
        await page.waitForTimeout(300);
        await page.mouse.click(cx, cy);
        const ok = await page
          .waitForFunction(done, arg, { timeout: 10_000, polling: 100 })
          .then(() => true)
          .catch(() => false);
        if (ok) return true;
      }
      return false;
    };
    // The animation goal's case: Walker2d's 1 000-step episode with three single models
    // (the bundled SAC and ROLLOUT, and SL dropped on the page) and the 5-member ensemble,
    // playing; its frames per second, then paused again.
    const playForecasts = async () => {
      const sl = 'walker2d-sl.safetensors';
      const dt = await page.evaluateHandle(({ name, data }) => {
        const dt = new DataTransfer();
        dt.items.add(new File([Uint8Array.from(atob(data), (c) => c.charCodeAt(0))], name));
        return dt;
      }, { name: sl, data: fs.readFileSync(path.join(root, 'data/models', sl)).toString('base64') });
      await page.dispatchEvent('#the_canvas_id', 'drop', { dataTransfer: dt });
      await page.waitForFunction((n) => (JSON.parse(window.rlsysidStatus).message ?? '').includes(n), sl, { timeout: 30_000, polling: 100 });
      await page.waitForFunction(() => JSON.parse(window.rlsysidStatus).ready, null, { timeout: READY_TIMEOUT_MS, polling: 100 });
      const st = await getStatus();
      const models = st.panels[0].runs.map((r) => r.label);
      if (!(await clickUntil(st.playback.play_button, () => JSON.parse(window.rlsysidStatus).playback.playing === true)))
        return fail('Walker2d: clicking Play did not start the clock');
      const a = { ...(await animation(page, ANIMATION_MS, 'forecasts')), episode_len: st.episode?.len, models, scores_running: (await getStatus()).scores_running };
      console.log(
        `browser test: the forecasts playing (Walker2d, ${a.episode_len} steps, ${models.join(', ')}): ${a.fps} frames a second ` +
          `(${a.frames} in ${a.seconds} s, rows ${a.rows.join(' to ')}; goal ${ANIMATION_GOAL_FPS}: ${a.fps >= ANIMATION_GOAL_FPS ? 'met' : 'missed'})`,
      );
      if (a.frames === 0) fail('Walker2d: no frame painted while playing');
      if (!(await clickUntil(st.playback.play_button, () => JSON.parse(window.rlsysidStatus).playback.playing === false))) fail('Walker2d: clicking Pause did not stop the clock');
      return a;
    };
    try {
      let st = await getStatus();
      if (!st.show_bands) {
        const [x0, y0, , y1] = st.bands_toggle;
        if (!(await clickUntil([x0 + 4, y0, x0 + 14, y1], () => JSON.parse(window.rlsysidStatus).show_bands === true)))
          throw new Error('clicking the bands toggle did not turn the bands back on');
      }
      for (const name of ['Walker2d', 'HalfCheetah']) {
        st = await getStatus();
        const sys = st.systems.find((x) => x.name === name);
        if (!sys || !sys.button) {
          fail(`system ${name}: no selector button (systems: ${st.systems.map((x) => x.name).join(', ')})`);
          continue;
        }
        const t = Date.now();
        const servedBefore = served.length;
        const switched = await clickUntil(sys.button, (n) => JSON.parse(window.rlsysidStatus).system === n, name);
        if (!switched) {
          fail(`system ${name}: clicking its button did not switch to it`);
          continue;
        }
        await page.waitForFunction(() => JSON.parse(window.rlsysidStatus).ready, null, { timeout: READY_TIMEOUT_MS, polling: 100 });
        const readyMs = Date.now() - t;
        await page.waitForTimeout(800);
        const sst = await getStatus();
        const shot = path.join(outDir, `playground-${name.toLowerCase()}.png`);
        await page.screenshot({ path: shot });
        const spng = readPng(shot);
        const download = transferred(served.slice(servedBefore));
        const row = { system: name, episode: sst.episode, ready_ms_after_click: readyMs, message: sst.message, missing: sys.missing, download, panels: [] };
        if (!(sst.episode?.name ?? '').startsWith(`${name.toLowerCase()}-mixed-test`)) fail(`system ${name}: episode ${sst.episode?.name} is not its D4RL-like test episode`);
        if (sst.message_is_error) fail(`system ${name}: ${sst.message}`);
        sst.panels.forEach((p, i) => {
          const where = `system ${name}, panel ${i + 1} (h = ${p.horizon})`;
          if (!p.rect) return fail(`${where}: no plot area reported`);
          if (!(p.plots > 0)) fail(`${where}: no plots`);
          if (p.runs.length === 0) fail(`${where}: no model rollouts`);
          const series = [{ label: 'true', colour: sst.true_colour.slice(0, 3) }, ...p.runs.map((r) => ({ label: r.label, colour: r.colour.slice(0, 3) }))];
          const counts = {};
          for (const r of p.runs) if (!r.done) fail(`${where}: ${r.label} not done`);
          for (const s of series) {
            const n = countIn(spng, p.rect, [s.colour], 30);
            counts[s.label] = n;
            if (n < MIN_PIXELS) fail(`${where}: only ${n} pixels of the ${s.label} colour ${s.colour} in its plot area`);
          }
          const banded = p.runs.filter((r) => r.band);
          const bandPx = banded.length ? countIn(spng, p.rect, banded.flatMap((r) => r.band.colours_on_screen.map((c) => c.slice(0, 3))), BAND_TOL) : 0;
          if (banded.length === 0) fail(`${where}: no ensemble band`);
          else {
            if (p.band_areas !== 2 * p.plots * banded.length) fail(`${where}: ${p.band_areas} band areas drawn, expected ${2 * p.plots * banded.length}`);
            if (bandPx < MIN_BAND_PIXELS) fail(`${where}: only ${bandPx} pixels of the band colours`);
          }
          row.panels.push({ panel: i + 1, horizon: p.horizon, plots: p.plots, band_areas: p.band_areas, band_pixels: bandPx, pixels: counts, runs: p.runs.map((r) => ({ label: r.label, rmse: r.rmse, skill: r.skill })) });
        });
        const colours = sst.panels[0].runs.map((r) => r.colour.slice(0, 3).join(','));
        if (new Set(colours).size !== colours.length) fail(`system ${name}: two models share a colour (${colours.join(' | ')})`);
        if (name === 'Walker2d') row.animation = await playForecasts();
        // its simulator view: the medium policy in its rollout model beside the real run
        const vs = (await getStatus()).view_buttons;
        if (!(await clickUntil(vs[1], () => { const s = JSON.parse(window.rlsysidStatus); return s.view === 'Simulator' && s.simulator.run?.done; })))
          fail(`system ${name}: clicking "Simulator" did not show a finished simulation`);
        else {
          await page.waitForTimeout(800);
          row.simulator = await simulatorShot(`playground-${name.toLowerCase()}-simulator.png`, `system ${name}, simulator`);
          if (!row.simulator.run?.recorded) fail(`system ${name}: the simulator's run has no real run beside it`);
          if (!(await clickUntil(vs[0], () => JSON.parse(window.rlsysidStatus).view === 'Forecasts'))) fail(`system ${name}: clicking "Forecasts" did not go back`);
        }
        // its body views away from row 0 (where every ghost lies on the truth): a click on
        // the timeline at 60 %, then the true body, the skeleton and each model's ghost
        const bst = await getStatus();
        const [tx0, ty0, tx1, ty1] = bst.playback.timeline;
        const tx = tx0 + 0.6 * (tx1 - tx0);
        if (!(await clickUntil([tx - 1, ty0, tx + 1, ty1], () => JSON.parse(window.rlsysidStatus).playback.row > 0)))
          fail(`system ${name}: clicking the timeline did not move the time`);
        else {
          await page.waitForTimeout(800);
          const at = await getStatus();
          const shot = path.join(outDir, `playground-${name.toLowerCase()}-body.png`);
          await page.screenshot({ path: shot });
          const bpng = readPng(shot);
          row.bodies = at.panels.map((p, i) => {
            const where = `system ${name}, panel ${i + 1} body view at row ${p.body.row}`;
            const b = bodyPixels(bpng, p.body, at.true_body_colour, at.true_colour, p.runs.flatMap((r) => r.ghost_on_screen));
            if (!b) fail(`${where}: not drawn`);
            else {
              if (b.true_body < MIN_PIXELS) fail(`${where}: only ${b.true_body} pixels of the true body's colour`);
              if (b.skeleton < 10) fail(`${where}: only ${b.skeleton} pixels of the skeleton's colour`);
              if (b.ghosts < MIN_PIXELS) fail(`${where}: only ${b.ghosts} pixels of the ghosts' colours`);
            }
            if (p.body.ghosts !== p.runs.length) fail(`${where}: ${p.body.ghosts} ghosts drawn for ${p.runs.length} models`);
            return { panel: i + 1, row: p.body.row, ghosts_drawn: p.body.ghosts, pixels: b };
          });
        }
        systems.push(row);
      }
    } catch (e) {
      fail(`system selector: ${e.message.split('\n')[0]}`);
    }
  }

  // 8. The core's rollout timed in wasm (`?bench=N`, the same call as the native
  // `cargo run --release -p rlsysid-web --no-default-features --example bench_rollout`).
  let wasmBench = null;
  if (!args.has('--no-bench')) {
    await page.goto(`${base}?bench=7`, { waitUntil: 'load' });
    try {
      await page.waitForFunction(() => window.rlsysidBench, null, { timeout: READY_TIMEOUT_MS, polling: 200 });
      wasmBench = JSON.parse(await page.evaluate(() => window.rlsysidBench));
    } catch (e) {
      fail(`the wasm benchmark did not finish (${e.message.split('\n')[0]})`);
    }
  }

  // 9. Console.
  for (const e of errors) fail(`console: ${e}`);

  const result = {
    ok: failures.length === 0,
    wasm: wasmFiles[0],
    wasm_bytes: wasmBytes,
    page_load_ms: loadMs,
    app_start_ms_since_navigation: timing.appStartPageMs && Math.round(timing.appStartPageMs),
    first_plot_ms_since_navigation: timing.firstPlotPageMs && Math.round(timing.firstPlotPageMs),
    ready_ms_since_navigation: timing.readyPageMs && Math.round(timing.readyPageMs),
    ready_ms_wall_from_goto: wallReadyMs,
    first_plot_ms_since_app_start: status?.first_plot_ms,
    first_hopper_band_frame_ms_since_navigation: firstBandFrame.ms,
    first_hopper_band_frame_both_panels_ms: firstBandFrame.both_panels_ms,
    first_frame_goal_ms: FIRST_FRAME_GOAL_MS,
    load_average_before: loadBefore,
    cores: os.cpus().length,
    first_screen: firstScreen && { ...firstScreen, goal_bytes: FIRST_SCREEN_GOAL_BYTES, met: firstScreen.sent_bytes <= FIRST_SCREEN_GOAL_BYTES },
    module: { bytes: wasmBytes, gzip_bytes: zlib.gzipSync(fs.readFileSync(path.join(dist, wasmFiles[0])), { level: 6 }).length, goal_bytes: MODULE_GOAL_BYTES, met: wasmBytes <= MODULE_GOAL_BYTES },
    first_frame_limit_ms: FIRST_FRAME_LIMIT_MS,
    frames_drawn: status?.frames,
    animation: {
      goal_fps: ANIMATION_GOAL_FPS,
      forecasts: systems.find((x) => x.system === 'Walker2d')?.animation ?? null,
      simulator: simulator?.animation ?? null,
    },
    episode: status?.episode,
    panels: status?.panels.map((p) => ({ horizon: p.horizon, hold_rmse: p.hold_rmse, constvel: p.constvel, file_constvel: p.file_scores?.constvel, runs: p.runs.map(({ label, rmse, skill, similarity, work_ms }) => ({ label, rmse, skill, similarity, work_ms })) })),
    pixels,
    bodies,
    simulator,
    interactions,
    bands,
    systems,
    wasm_bench: wasmBench,
    console: consoleLines,
    failures,
    screenshot: path.relative(root, shotPath),
  };
  fs.writeFileSync(path.join(outDir, 'result.json'), JSON.stringify(result, null, 2));
  console.log(consoleLines.map((l) => `console ${l}`).join('\n'));
  console.log(
    `browser test: .wasm ${(wasmBytes / 1e6).toFixed(2)} MB (${(result.module.gzip_bytes / 1e6).toFixed(2)} MB gzip; goal ${MODULE_GOAL_BYTES / 1e6} MB: ${result.module.met ? 'met' : 'missed'}); first plot ${result.first_plot_ms_since_navigation} ms after navigation ` +
      `(app started at ${result.app_start_ms_since_navigation} ms, first plot ${result.first_plot_ms_since_app_start} ms later, ` +
      `${result.frames_drawn} frames); all rollouts done ${result.ready_ms_since_navigation} ms after navigation`,
  );
  for (const p of result.panels ?? []) {
    console.log(
      `  h = ${p.horizon}: hold RMSE ${p.hold_rmse?.toFixed(4)}; constvel RMSE ${p.constvel?.rmse?.toFixed(4)} skill ${p.constvel?.skill?.toFixed(3)} (whole file ${p.file_constvel?.rmse?.toFixed(4)}, skill ${p.file_constvel?.skill?.toFixed(3)}); ` +
        p.runs.map((r) => `${r.label} RMSE ${r.rmse?.toFixed(4)} skill ${r.skill?.toFixed(3)} sparse similarity ${r.similarity?.toFixed(3)} (${r.work_ms} ms of rollout)`).join('; '),
    );
  }
  for (const b of bodies) console.log(`  panel ${b.panel} body view: row ${b.row}, ${b.ghosts_drawn} ghosts; ${JSON.stringify(b.pixels)} px`);
  if (simulator) {
    const r = simulator.run;
    console.log(
      `  simulator: ${r.level} policy in ${r.model}: real return ${r.real_return?.toFixed(1)} in ${r.real_len} steps, model ${r.model_return?.toFixed(1)} in ${r.model_len} steps; ` +
        `leaves the real run at step ${r.leaves_at}; ${JSON.stringify(simulator.pixels)} px`,
    );
    const o = simulator.offline?.run;
    if (o) console.log(`  simulator: offline policy in ${o.model}: real return ${o.real_return?.toFixed(1)} in ${o.real_len} steps, model ${o.model_return?.toFixed(1)} in ${o.model_len}; leaves at ${o.leaves_at}`);
  }
  for (const i of interactions) console.log(`  ${i.ok === null ? 'skipped' : i.ok ? 'ok' : 'FAILED'}: ${i.what} -> ${i.message}`);
  for (const [when, rows] of Object.entries(bands)) {
    for (const b of rows ?? []) {
      console.log(`  bands ${when}: panel ${b.panel} (h = ${b.horizon}): ${b.pixels} px of band colours, ${b.band_areas} band areas over ${b.plots} plots`);
      for (const e of b.ensembles) {
        console.log(
          `    ${e.label} (${e.members} members, spread scale ${e.spread_scale?.toFixed(3)}): predicted error ${e.predicted_error?.toFixed(3)}, actual ${e.actual_error?.toFixed(3)}; ` +
            `coverage 50 % ${e.coverage?.[0]?.toFixed(2)}, 90 % ${e.coverage?.[1]?.toFixed(2)}; error correlation ${e.error_correlation == null ? 'n/a' : e.error_correlation.toFixed(2)}`,
        );
      }
    }
  }
  console.log(
    `  first Hopper frame with the rollout model and a band: ${result.first_hopper_band_frame_ms_since_navigation} ms after navigation ` +
      `(both panels ${result.first_hopper_band_frame_both_panels_ms} ms; goal ${FIRST_FRAME_GOAL_MS} ms, limit ${FIRST_FRAME_LIMIT_MS} ms)`,
  );
  for (const s of systems) {
    console.log(`  system ${s.system}: episode ${s.episode?.name} (${s.episode?.len} steps), ready ${s.ready_ms_after_click} ms after the click, downloaded ${(s.download.sent_bytes / 1e6).toFixed(2)} MB gzip in ${s.download.requests} requests${s.missing?.length ? `; not bundled: ${s.missing.join(', ')}` : ''}`);
    if (s.simulator?.run) {
      const r = s.simulator.run;
      console.log(`    simulator: ${r.level} in ${r.model}: real ${r.real_return?.toFixed(1)} in ${r.real_len} steps, model ${r.model_return?.toFixed(1)} in ${r.model_len}; leaves at ${r.leaves_at}; ${JSON.stringify(s.simulator.pixels)} px`);
    }
    for (const b of s.bodies ?? []) console.log(`    panel ${b.panel} body view: row ${b.row}, ${b.ghosts_drawn} ghosts; ${JSON.stringify(b.pixels)} px`);
    for (const p of s.panels) {
      console.log(
        `    panel ${p.panel} (h = ${p.horizon}): ${p.plots} plots, ${p.band_areas} band areas, ${p.band_pixels} px of band colours; ` +
          Object.entries(p.pixels).map(([k, n]) => `${k} ${n} px`).join(', '),
      );
    }
  }
  for (const [what, a] of Object.entries(result.animation)) {
    if (a && typeof a === 'object')
      console.log(`  animation, ${what}: ${a.fps} frames a second (${a.frames} in ${a.seconds} s, rows ${a.rows.join(' to ')}; goal ${ANIMATION_GOAL_FPS}, reported)`);
  }
  for (const b of wasmBench ?? []) {
    console.log(`  wasm rollout ${b.model} h = ${b.horizon} (${b.episode_len} steps): best ${b.best_ms.toFixed(1)} ms, median ${b.median_ms.toFixed(1)} ms`);
  }
  console.log(`  screenshot: ${result.screenshot}`);
  if (args.has('--keep-open')) await new Promise(() => {});
  exitCode = failures.length === 0 ? 0 : 1;
  console.log(exitCode === 0 ? 'browser test: PASS' : `browser test: FAIL (${failures.length})`);
} catch (e) {
  console.error(`browser test: ${e.stack ?? e}`);
  exitCode = 1;
} finally {
  await context.close();
  server.close();
  fs.rmSync(userDataDir, { recursive: true, force: true });
}
process.exit(exitCode);
