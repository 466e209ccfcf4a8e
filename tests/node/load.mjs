// Loads the wasm-pack build of the core crate (pkg/, --target web) in Node: the same
// package a browser imports, initialised synchronously from the .wasm bytes.
import { readFileSync } from 'node:fs';
import * as core from '../../pkg/rlsysid_core.js';

core.initSync({ module: readFileSync(new URL('../../pkg/rlsysid_core_bg.wasm', import.meta.url)) });

export default core;
export const fixture = (name) => readFileSync(new URL(`../fixtures/${name}`, import.meta.url));
