// Benchmark: the wasm rollouts of tests/node/bench-cases.mjs in Node, with both of the
// package's modules where Node runs relaxed SIMD (Node 20: with
// --experimental-wasm-relaxed-simd), else the simd128 one. Prints one JSON line per module,
// model and horizon.
//   node [--experimental-wasm-relaxed-simd] tests/node/bench.mjs [REPS (default 15)]
import { readFileSync } from 'node:fs';
import { relaxedSimd, wasmFiles } from '../../pkg/simd.js';
import { benchRollouts } from './bench-cases.mjs';

const root = new URL('../../', import.meta.url);
const reps = Number(process.argv[2] ?? 15);
const cores = {};
for (const v of relaxedSimd ? ['simd128', 'relaxed'] : ['simd128']) {
  // a query makes each import its own instance of the glue, with its own wasm module
  cores[v] = await import(`../../pkg/rlsysid_core.js?${v}`);
  cores[v].initSync({ module: readFileSync(new URL(`pkg/${wasmFiles[v]}`, root)) });
}
for (const r of await benchRollouts(cores, async (p) => readFileSync(new URL(p, root)), reps, 'wasm-node')) {
  console.log(JSON.stringify(r));
}
