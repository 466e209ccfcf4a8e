// Benchmark: the same wasm rollouts as tests/node/bench.mjs, in headless Chromium instead
// of Node: the npm build of the core crate (pkg/) on the paper-size model and 1000-step
// episode that `bench-rollout` wrote to target/bench-rollout/, and on the shipped Hopper
// models (data/models) on the longest bundled test episode. Serves the repository's pkg/,
// target/bench-rollout/ and data/models/ on 127.0.0.1 and prints the same JSON lines as the
// Node benchmark, with runner "wasm-chromium".
//
//   node tests/browser/bench-rollout.mjs [REPS (default 15)]
//
// Needs Chromium (CHROMIUM, default /usr/bin/chromium) and this folder's npm packages
// (bash scripts/setup.sh browser).

import fs from 'node:fs';
import http from 'node:http';
import os from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

import { chromium } from 'playwright-core';

const root = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '../..');
const reps = Number(process.argv[2] ?? 15);
const served = ['pkg', 'target/bench-rollout', 'data/models'].map((d) => path.join(root, d));
const types = { '.js': 'text/javascript; charset=utf-8', '.wasm': 'application/wasm', '.html': 'text/html; charset=utf-8' };

// The page: the same timing loop as the Node benchmark, results posted to window.result.
const page = `<!doctype html><script type="module">
import init, * as core from '/pkg/rlsysid_core.js';
await init();
const bytes = async (u) => new Uint8Array(await (await fetch(u)).arrayBuffer());
const reps = ${reps};
function time(model, eps, i, h) {
  core.rollout(model, eps, i, h).free();
  const t = [];
  for (let k = 0; k < reps; k++) {
    const s = performance.now();
    const r = core.rollout(model, eps, i, h);
    t.push(performance.now() - s);
    r.free();
  }
  t.sort((a, b) => a - b);
  return { reps, median_ms: +t[reps >> 1].toFixed(2), min_ms: +t[0].toFixed(2) };
}
const out = [];
try {
  const paper = new core.Model(await bytes('/target/bench-rollout/paper-model.safetensors'));
  const ep = new core.Episodes(await bytes('/target/bench-rollout/episode-1000.safetensors'));
  for (const h of [50, 500]) out.push({ runner: 'wasm-chromium', horizon: h, steps: 1000, ...time(paper, ep, 0, h) });
  const test = new core.Episodes(await bytes('/data/models/hopper-test-episodes.safetensors'));
  let longest = 0;
  for (let i = 1; i < test.count; i++) if (test.length(i) > test.length(longest)) longest = i;
  for (const name of ['hopper-sac', 'hopper-sl']) {
    const model = new core.Model(await bytes('/data/models/' + name + '.safetensors'));
    for (const h of [50, 500]) out.push({ runner: 'wasm-chromium', model: name, episode: test.name(longest), horizon: h, steps: test.length(longest), ...time(model, test, longest, h) });
  }
  window.result = JSON.stringify(out);
} catch (e) {
  window.result = JSON.stringify({ error: String(e) });
}
</script>`;

const server = http.createServer((req, res) => {
  const p = path.normalize(decodeURIComponent(new URL(req.url, 'http://127.0.0.1').pathname));
  if (p === '/' || p === '/bench.html') {
    res.writeHead(200, { 'content-type': types['.html'] }).end(page);
    return;
  }
  const file = path.join(root, p);
  if (!served.some((d) => file.startsWith(d + path.sep)) || !fs.existsSync(file) || !fs.statSync(file).isFile()) {
    res.writeHead(404).end('not found');
    return;
  }
  res.writeHead(200, { 'content-type': types[path.extname(file)] ?? 'application/octet-stream', 'cache-control': 'no-store' });
  fs.createReadStream(file).pipe(res);
});
await new Promise((ok) => server.listen(0, '127.0.0.1', ok));

const userDataDir = fs.mkdtempSync(path.join(os.tmpdir(), 'rlsysid-bench-'));
const context = await chromium.launchPersistentContext(userDataDir, {
  executablePath: process.env.CHROMIUM ?? '/usr/bin/chromium',
  headless: true,
  args: ['--no-sandbox', '--disable-gpu', '--no-first-run', '--disable-background-networking', '--disable-component-update'],
});
let code = 0;
try {
  const tab = context.pages()[0] ?? (await context.newPage());
  await tab.goto(`http://127.0.0.1:${server.address().port}/bench.html`, { waitUntil: 'load' });
  await tab.waitForFunction(() => window.result, null, { timeout: 300_000, polling: 200 });
  const result = JSON.parse(await tab.evaluate(() => window.result));
  if (result.error) {
    console.error(`bench-rollout (Chromium): ${result.error}`);
    code = 1;
  } else {
    for (const r of result) console.log(JSON.stringify(r));
  }
} catch (e) {
  console.error(`bench-rollout (Chromium): ${e.message.split('\n')[0]}`);
  code = 1;
} finally {
  await context.close();
  server.close();
  fs.rmSync(userDataDir, { recursive: true, force: true });
}
process.exit(code);
