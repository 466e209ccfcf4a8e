// Benchmark: the wasm (Node) rollout of the same 1000-step episode and paper-size model
// that `cargo run --release -p rlsysid-tests --bin bench-rollout` wrote to
// target/bench-rollout/. Prints one JSON line per horizon with the median of REPS runs.
import { readFileSync } from 'node:fs';
import core from './load.mjs';

const dir = new URL('../../target/bench-rollout/', import.meta.url);
const model = new core.Model(readFileSync(new URL('paper-model.safetensors', dir)));
const eps = new core.Episodes(readFileSync(new URL('episode-1000.safetensors', dir)));
const reps = Number(process.argv[2] ?? 15);
for (const h of [50, 500]) {
  core.rollout(model, eps, 0, h).free();
  const times = [];
  for (let i = 0; i < reps; i++) {
    const t = performance.now();
    const r = core.rollout(model, eps, 0, h);
    times.push(performance.now() - t);
    r.free();
  }
  times.sort((a, b) => a - b);
  console.log(JSON.stringify({ runner: 'wasm-node', horizon: h, steps: 1000, reps, median_ms: +times[reps >> 1].toFixed(2), min_ms: +times[0].toFixed(2) }));
}
