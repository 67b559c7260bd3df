// types.test.mjs — index.d.ts (hand-written) declares what src/index.js exports, and the
// methods it declares on SkyModel, SkyMap and SkyRenderer exist (no TypeScript needed).
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import * as pkg from '../src/index.js';

const dts = readFileSync(new URL('../index.d.ts', import.meta.url), 'utf8');

test('index.d.ts declares exactly the runtime exports of src/index.js', () => {
  const declared = new Set([...dts.matchAll(/^export declare (?:class|function|const) (\w+)/gm)].map((m) => m[1]));
  const exported = new Set(Object.keys(pkg));
  assert.deepEqual([...exported].filter((k) => !declared.has(k)).sort(), [], 'exported but not declared');
  assert.deepEqual([...declared].filter((k) => !exported.has(k)).sort(), [], 'declared but not exported');
});

/** Method and property names declared in `declare class NAME { ... }`. */
function members(name) {
  const start = dts.indexOf(`export declare class ${name} `);
  assert.ok(start >= 0, `no class ${name} in index.d.ts`);
  const body = dts.slice(dts.indexOf('{', start) + 1, dts.indexOf('\n}', start));
  return [...body.matchAll(/^ {2}(?:readonly )?(\w+)[(?:]/gm)].map((m) => m[1]).filter((m) => m !== 'constructor');
}

test('declared members exist on the classes', () => {
  for (const [name, cls] of [['SkyModel', pkg.SkyModel], ['SkyMap', pkg.SkyMap], ['SkyRenderer', pkg.SkyRenderer]]) {
    const names = members(name);
    assert.ok(names.length > 3, name);
    for (const m of names) {
      const onPrototype = m in cls.prototype;
      // Instance fields (set in the constructor) are checked on an instance below.
      if (!onPrototype) assert.ok(INSTANCE_FIELDS[name].includes(m), `${name}.${m} is declared but neither a method nor a known field`);
    }
  }
});

const INSTANCE_FIELDS = {
  SkyModel: ['info'],
  SkyMap: ['rows', 'cols', 'values', 'altitude_m', 'sun_elevation_deg', 'horizon_deg', 'space_rad'],
  SkyRenderer: ['gl'],
};

test('the instance fields are set', async () => {
  const { makeFixtureModel } = await import('./fixture.mjs');
  const model = pkg.loadModel(makeFixtureModel({ A: 3, S: 5, E: 8, Z: 6, terms: 3 }));
  for (const f of INSTANCE_FIELDS.SkyModel) assert.ok(f in model, f);
  const map = model.skyMap(100, 10);
  for (const f of INSTANCE_FIELDS.SkyMap) assert.ok(f in map, f);
  for (const k of Object.keys(model.info)) assert.match(dts, new RegExp(`readonly ${k}:`), `info.${k} is not declared`);
});
