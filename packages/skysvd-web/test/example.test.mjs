// example.test.mjs — examples/sky.mjs (the docs' example) runs on the test model and refuses a
// file that is not a model with the reader's message.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { spawnSync } from 'node:child_process';
import { mkdtempSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { fileURLToPath } from 'node:url';

const EXAMPLE = fileURLToPath(new URL('../examples/sky.mjs', import.meta.url));
const MODEL = process.env.SKYSVD_TEST_MODEL;

test('examples/sky.mjs prints the sky of the test model', { skip: !MODEL && 'set SKYSVD_TEST_MODEL' }, () => {
  const r = spawnSync(process.execPath, [EXAMPLE, MODEL], { encoding: 'utf8' });
  assert.equal(r.status, 0, r.stderr);
  assert.match(r.stdout, /^model: \d+ terms, sky map \d+ x \d+$/m);
  const zenith = r.stdout.match(/zenith radiance\s+W m\^-2 sr\^-1 ([\d.]+) ([\d.]+) ([\d.]+)/);
  assert.ok(zenith && +zenith[3] > +zenith[1], 'a blue zenith');
  assert.match(r.stdout, /zenith codes \d+ \d+ \d+/);
});

test('examples/sky.mjs names what is wrong with a bad file', () => {
  const dir = mkdtempSync(join(tmpdir(), 'skysvd-example-'));
  const bad = join(dir, 'bad.skysvd');
  writeFileSync(bad, 'this is not a model, only some text that is long enough');
  const r = spawnSync(process.execPath, [EXAMPLE, bad], { encoding: 'utf8' });
  assert.equal(r.status, 1);
  assert.match(r.stderr, /wrong magic/);
});
