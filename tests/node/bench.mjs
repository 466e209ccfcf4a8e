// Benchmark: the wasm rollouts of tests/node/bench-cases.mjs in Node. Prints one JSON line
// per model and horizon.
//   node tests/node/bench.mjs [REPS (default 15)]
import { readFileSync } from 'node:fs';
import core from './load.mjs';
import { benchRollouts } from './bench-cases.mjs';

const root = new URL('../../', import.meta.url);
const reps = Number(process.argv[2] ?? 15);
for (const r of await benchRollouts(core, async (p) => readFileSync(new URL(p, root)), reps, 'wasm-node')) {
  console.log(JSON.stringify(r));
}
