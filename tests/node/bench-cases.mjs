// The wasm rollout benchmark's cases, shared by Node (tests/node/bench.mjs) and headless
// Chromium (tests/browser/bench-rollout.mjs): the paper-size model on the 1000-step episode
// that `bench-rollout` wrote to target/bench-rollout/, and the shipped Hopper models
// (data/models, 3 × 128) on the longest bundled test episode, the one the playground opens
// on; h = 50 and 500, median and best of `reps` runs after one warm-up.
//
// `bytes(path)` reads a file by its path from the repository's root (fs in Node, fetch in
// the browser). Returns one record per model and horizon.
export async function benchRollouts(core, bytes, reps, runner) {
  const time = (model, eps, i, h) => {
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
  };
  const out = [];
  const paper = new core.Model(await bytes('target/bench-rollout/paper-model.safetensors'));
  const ep = new core.Episodes(await bytes('target/bench-rollout/episode-1000.safetensors'));
  for (const h of [50, 500]) out.push({ runner, horizon: h, steps: 1000, ...time(paper, ep, 0, h) });
  const test = new core.Episodes(await bytes('data/models/hopper-test-episodes.safetensors'));
  let longest = 0;
  for (let i = 1; i < test.count; i++) if (test.length(i) > test.length(longest)) longest = i;
  for (const name of ['hopper-sac', 'hopper-sl']) {
    const model = new core.Model(await bytes(`data/models/${name}.safetensors`));
    for (const h of [50, 500]) {
      out.push({ runner, model: name, episode: test.name(longest), horizon: h, steps: test.length(longest), ...time(model, test, longest, h) });
    }
  }
  return out;
}
