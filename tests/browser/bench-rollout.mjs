// Benchmark: the wasm rollouts of tests/node/bench-cases.mjs (the paper-size model and
// the shipped Hopper models) in headless Chromium instead of Node, through the npm build of
// the core crate (pkg/), with both of its modules where Chromium runs relaxed SIMD. Serves the repository's pkg/, target/bench-rollout/, data/models/
// and tests/node/ on 127.0.0.1 and prints the same JSON lines as the Node benchmark, with
// runner "wasm-chromium".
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
const served = ['pkg', 'target/bench-rollout', 'data/models', 'tests/node'].map((d) => path.join(root, d));
const types = { '.js': 'text/javascript; charset=utf-8', '.mjs': 'text/javascript; charset=utf-8', '.wasm': 'application/wasm', '.html': 'text/html; charset=utf-8' };

// The page: the cases of tests/node/bench-cases.mjs, results posted to window.result.
const page = `<!doctype html><script type="module">
try {
  const { relaxedSimd, wasmFiles } = await import('/pkg/simd.js');
  const cores = {};
  for (const v of relaxedSimd ? ['simd128', 'relaxed'] : ['simd128']) {
    // a query makes each import its own instance of the glue, with its own wasm module
    cores[v] = await import('/pkg/rlsysid_core.js?' + v);
    await cores[v].default({ module_or_path: '/pkg/' + wasmFiles[v] });
  }
  const { benchRollouts } = await import('/tests/node/bench-cases.mjs');
  const bytes = async (p) => new Uint8Array(await (await fetch('/' + p)).arrayBuffer());
  window.result = JSON.stringify(await benchRollouts(cores, bytes, ${reps}, 'wasm-chromium'));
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
