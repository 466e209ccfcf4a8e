// The npm package rolls out the natively written fixture model and matches the native
// predictions (tests/fixtures/fixture-expected.json) to 1e-5.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import core, { fixture } from './load.mjs';

const expected = JSON.parse(fixture('fixture-expected.json').toString());

test('fixture model and episodes load with their metadata', () => {
  const model = new core.Model(fixture('fixture-model.safetensors'));
  assert.equal(model.env, 'Hopper');
  assert.equal(model.algorithm, 'untrained');
  assert.deepEqual(model.targetNames(), ['rootx', 'rootz', 'rooty', 'thigh', 'leg', 'foot']);
  const meta = JSON.parse(model.metadataJson());
  assert.equal(meta.window, 20);
  assert.deepEqual(meta.network.hidden, [64, 64]);
  const eps = new core.Episodes(fixture('fixture-episodes.safetensors'));
  assert.equal(eps.count, 2);
  assert.equal(eps.length(0), 120);
  assert.equal(eps.trueQpos(0).length, 120 * 6);
});

test('rollouts match the native ones to 1e-5', () => {
  const model = new core.Model(fixture('fixture-model.safetensors'));
  const eps = new core.Episodes(fixture('fixture-episodes.safetensors'));
  assert.equal(expected.length, 4);
  for (const e of expected) {
    const r = core.rollout(model, eps, e.episode, e.horizon);
    const q = r.qpos();
    assert.equal(q.length, e.qpos.length);
    let worst = 0;
    for (let i = 0; i < q.length; i++) worst = Math.max(worst, Math.abs(q[i] - e.qpos[i]));
    assert.ok(worst < 1e-5, `episode ${e.episode} h ${e.horizon}: max difference ${worst}`);
    assert.ok(Math.abs(r.rmse - e.rmse) < 1e-5, `rmse ${r.rmse} vs ${e.rmse}`);
    const resets = Array.from(r.resets());
    assert.equal(resets[1], e.horizon);
    assert.deepEqual(JSON.parse(r.toJson()).resets, resets);
  }
});

test('bad input gives a JavaScript Error with the reason', () => {
  assert.throws(() => new core.Model(new Uint8Array([1, 2, 3, 4, 5, 6, 7, 8, 9])), /not a safetensors file/);
  assert.throws(() => new core.Model(fixture('fixture-episodes.safetensors')), /not a model/);
  const model = new core.Model(fixture('fixture-model.safetensors'));
  const eps = new core.Episodes(fixture('fixture-episodes.safetensors'));
  assert.throws(() => core.rollout(model, eps, 7, 50), /no episode 7/);
  assert.throws(() => core.rollout(model, eps, 0, 0), /at least 1/);
});
