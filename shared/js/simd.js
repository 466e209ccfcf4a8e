// Which of the package's two wasm modules to load (copied into pkg/ by scripts/build-pkg.sh).
//
// rlsysid_core_relaxed_bg.wasm is built with relaxed SIMD, whose f32x4.relaxed_madd runs
// the rollout's inner loop as fused multiply-adds (plain simd128 has no FMA): 1.2–1.3×
// faster rollouts in V8. rlsysid_core_bg.wasm is plain simd128 and runs in every engine
// with wasm SIMD. Both have the same exports and the same JavaScript glue; an engine
// without relaxed SIMD refuses the first at compile time, so the choice is made here, by
// validating the smallest module that uses relaxed_madd.
//
//   import init from './pkg/rlsysid_core.js';
//   import { wasmUrl } from './pkg/simd.js';
//   await init({ module_or_path: wasmUrl });                    // browser
//   initSync({ module: readFileSync(wasmUrl) });                // Node

// (module (func (result v128) v128.const 0 v128.const 0 v128.const 0 f32x4.relaxed_madd))
const zero = [0xfd, 0x0c, ...new Array(16).fill(0)];
const body = [0x00, ...zero, ...zero, ...zero, 0xfd, 0x85, 0x02, 0x0b];
const probe = new Uint8Array([
  0x00, 0x61, 0x73, 0x6d, 0x01, 0x00, 0x00, 0x00, // magic, version 1
  0x01, 0x05, 0x01, 0x60, 0x00, 0x01, 0x7b, // types: () -> v128
  0x03, 0x02, 0x01, 0x00, // one function of type 0
  0x0a, body.length + 2, 0x01, body.length, ...body, // its code
]);

/** Whether this engine runs relaxed SIMD. */
export const relaxedSimd = WebAssembly.validate(probe);

/** The module to load here: `relaxed` or `simd128`. */
export const variant = relaxedSimd ? 'relaxed' : 'simd128';

/** The file of each module, beside this one. */
export const wasmFiles = { relaxed: 'rlsysid_core_relaxed_bg.wasm', simd128: 'rlsysid_core_bg.wasm' };

/** The URL of the module to load here. */
export const wasmUrl = new URL(wasmFiles[variant], import.meta.url);
