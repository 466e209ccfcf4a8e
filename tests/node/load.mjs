// Loads the npm package (pkg/, wasm-pack's --target web build) in Node: the same package a
// browser imports, initialised synchronously with the module pkg/simd.js picks for this
// engine (relaxed SIMD where it validates, else simd128). RLSYSID_WASM=relaxed or simd128
// asks for one; asking for one the engine cannot run is an error rather than a fallback, so
// a test run meant for the relaxed module cannot pass on the other.
import { readFileSync } from 'node:fs';
import * as core from '../../pkg/rlsysid_core.js';
import { relaxedSimd, variant as detected, wasmFiles } from '../../pkg/simd.js';

export const variant = process.env.RLSYSID_WASM || detected;
if (!(variant in wasmFiles)) {
  throw new Error(`RLSYSID_WASM=${variant}: expected one of ${Object.keys(wasmFiles).join(', ')}`);
}
if (variant === 'relaxed' && !relaxedSimd) {
  throw new Error(`RLSYSID_WASM=relaxed, but Node ${process.version} does not run relaxed SIMD (Node 20 needs --experimental-wasm-relaxed-simd)`);
}
core.initSync({ module: readFileSync(new URL(`../../pkg/${wasmFiles[variant]}`, import.meta.url)) });

export default core;
export const fixture = (name) => readFileSync(new URL(`../fixtures/${name}`, import.meta.url));
