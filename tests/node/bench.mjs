// Benchmark: the wasm (Node) rollout of the same 1000-step episode and paper-size model
// that `cargo run --release -p rlsysid-tests --bin bench-rollout` wrote to
// target/bench-rollout/, and of the shipped Hopper models (data/models, 3 × 128) on the
// longest bundled test episode (the one the playground opens on). Prints one JSON line per
// model and horizon with the median of REPS runs.
import { readFileSync } from 'node:fs';
import core from './load.mjs';

const reps = Number(process.argv[2] ?? 15);
const dir = new URL('../../target/bench-rollout/', import.meta.url);
const data = new URL('../../data/models/', import.meta.url);

function time(model, eps, i, h) {
  core.rollout(model, eps, i, h).free();
  const times = [];
  for (let k = 0; k < reps; k++) {
    const t = performance.now();
    const r = core.rollout(model, eps, i, h);
    times.push(performance.now() - t);
    r.free();
  }
  times.sort((a, b) => a - b);
  return { reps, median_ms: +times[reps >> 1].toFixed(2), min_ms: +times[0].toFixed(2) };
}

const paper = new core.Model(readFileSync(new URL('paper-model.safetensors', dir)));
const ep1000 = new core.Episodes(readFileSync(new URL('episode-1000.safetensors', dir)));
for (const h of [50, 500]) {
  console.log(JSON.stringify({ runner: 'wasm-node', horizon: h, steps: 1000, ...time(paper, ep1000, 0, h) }));
}

const test = new core.Episodes(readFileSync(new URL('hopper-test-episodes.safetensors', data)));
let longest = 0;
for (let i = 1; i < test.count; i++) if (test.length(i) > test.length(longest)) longest = i;
for (const name of ['hopper-sac', 'hopper-sl']) {
  const model = new core.Model(readFileSync(new URL(`${name}.safetensors`, data)));
  for (const h of [50, 500]) {
    console.log(JSON.stringify({ runner: 'wasm-node', model: name, episode: test.name(longest), horizon: h, steps: test.length(longest), ...time(model, test, longest, h) }));
  }
}
