// The wasm rollout benchmark's cases, shared by Node (tests/node/bench.mjs) and headless
// Chromium (tests/browser/bench-rollout.mjs): the paper-size model on the 1000-step episode
// that `bench-rollout` wrote to target/bench-rollout/, and the shipped Hopper models
// (data/models, 3 × 128) on the longest bundled test episode, the one the playground opens
// on; h = 50 and 500, median and best of `reps` runs after one warm-up.
//
// `cores` maps each of the package's modules loaded here (`simd128`, and `relaxed` where
// the engine runs it: pkg/simd.js) to its initialised glue; the runs of a case alternate
// between them, so the ratio between the two is measured on the same machine state.
// `bytes(path)` reads a file by its path from the repository's root (fs in Node, fetch in
// the browser). Returns one record per module, model and horizon.
export async function benchRollouts(cores, bytes, reps, runner) {
  const out = [];
  const variants = Object.keys(cores);
  const load = async (what, path) => Object.fromEntries(await Promise.all(variants.map(async (v) => [v, new cores[v][what](await bytes(path))])));
  const time = (models, eps, i, h, record) => {
    const t = Object.fromEntries(variants.map((v) => [v, []]));
    for (let k = -1; k < reps; k++) {
      for (const v of variants) {
        const s = performance.now();
        const r = cores[v].rollout(models[v], eps[v], i, h);
        if (k >= 0) t[v].push(performance.now() - s);
        r.free();
      }
    }
    for (const v of variants) {
      t[v].sort((a, b) => a - b);
      out.push({ runner, wasm: v, ...record, horizon: h, reps, median_ms: +t[v][reps >> 1].toFixed(2), min_ms: +t[v][0].toFixed(2) });
    }
  };
  const paper = await load('Model', 'target/bench-rollout/paper-model.safetensors');
  const ep = await load('Episodes', 'target/bench-rollout/episode-1000.safetensors');
  for (const h of [50, 500]) time(paper, ep, 0, h, { steps: 1000 });
  const test = await load('Episodes', 'data/models/hopper-test-episodes.safetensors');
  const any = test[variants[0]];
  let longest = 0;
  for (let i = 1; i < any.count; i++) if (any.length(i) > any.length(longest)) longest = i;
  for (const name of ['hopper-sac', 'hopper-sl']) {
    const model = await load('Model', `data/models/${name}.safetensors`);
    for (const h of [50, 500]) time(model, test, longest, h, { model: name, episode: any.name(longest), steps: any.length(longest) });
  }
  return out;
}
