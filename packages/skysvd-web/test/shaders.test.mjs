// shaders.test.mjs — the generated shader modules are what scripts/gen-shaders.mjs makes of
// shaders/ now, and the package's GLSL is the files' (includes resolved).
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { relative } from 'node:path';
import { generate, assemble } from '../../../scripts/gen-shaders.mjs';
import * as SH from '../src/shaders.generated.js';

const root = new URL('../../../', import.meta.url).pathname;

test('the generated shader modules are up to date (node scripts/gen-shaders.mjs)', () => {
  for (const [path, text] of Object.entries(generate())) {
    assert.ok(readFileSync(path, 'utf8') === text, `${relative(root, path)} is out of date: run node scripts/gen-shaders.mjs`);
  }
});

test('the package runs the GLSL of shaders/', () => {
  for (const [name, file] of [['FULLSCREEN_VERT', 'fullscreen.vert'], ['RECONSTRUCT_FRAG', 'reconstruct.frag'], ['SKY_FRAG', 'sky.frag'], ['PROBE_FRAG', 'probe.frag'], ['AERIAL_PROBE_FRAG', 'aerial_probe.frag']]) {
    assert.equal(SH[name], assemble(`${root}shaders/${file}.glsl`), name);
    assert.ok(SH[name].startsWith('#version 300 es\n'), name);
    assert.ok(!SH[name].includes('#include'), name);
  }
  assert.equal(SH.SKYSVD_COMMON, readFileSync(`${root}shaders/skysvd_common.glsl`, 'utf8'));
  // The pure-function library declares no uniform, sampler or texture (naga validates it as
  // GLSL 4.50, which wants those bound explicitly).
  const code = SH.SKYSVD_COMMON.replace(/\/\/.*$/gm, '');
  assert.doesNotMatch(code, /\b(uniform|sampler\w*|texture\w*|#version|precision)\b/);
});
