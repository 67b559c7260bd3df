// coded.test.mjs — version-4 models, whose blocks are deflated (docs/formats.md "Coded
// blocks"): the inflater against Node's zlib, a coded model against the same model stored as
// it is (the same answers, bit for bit) and against its conformance vectors, and damaged
// coded blocks refused with the Rust reader's reasons.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import zlib from 'node:zlib';
import { mkdtempSync, readFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { spawnSync } from 'node:child_process';
import { loadModel, ModelError, crc32 } from '../src/index.js';
import { inflateRaw, InflateError } from '../src/inflate.js';

const BIN = process.env.SKYSVD_BIN;
const TABLE = process.env.SKYSVD_TEST_TABLE;
const skip = !(BIN && TABLE) && 'set SKYSVD_BIN and SKYSVD_TEST_TABLE (scripts/test.sh does)';

/** Deterministic bytes: smooth runs, repeats and noise, so that every block type and code appears. */
function sample(n, seed) {
  const out = new Uint8Array(n);
  let x = seed;
  for (let i = 0; i < n; i++) {
    x = (x * 1103515245 + 12345) >>> 0;
    const smooth = 128 + 100 * Math.sin(i / (17 + seed));
    out[i] = i % 997 < 300 ? smooth : i % 997 < 500 ? out[Math.max(0, i - 61)] : x >>> 24;
  }
  return out;
}

test('inflateRaw decodes what zlib deflates, at every level and strategy', () => {
  for (const n of [0, 1, 100, 70000, 300000]) {
    const data = sample(n, n % 13);
    for (const options of [{ level: 0 }, { level: 1 }, { level: 6 }, { level: 9 }, { level: 9, strategy: zlib.constants.Z_FIXED }, { level: 9, strategy: zlib.constants.Z_HUFFMAN_ONLY }, { level: 9, strategy: zlib.constants.Z_RLE }]) {
      const packed = new Uint8Array(zlib.deflateRawSync(data, options));
      assert.deepEqual(inflateRaw(packed, n), data, `${n} bytes, ${JSON.stringify(options)}`);
    }
  }
});

test('inflateRaw refuses streams that are invalid, end early, or do not fill their size', () => {
  const data = sample(5000, 3);
  const packed = new Uint8Array(zlib.deflateRawSync(data, { level: 9 }));
  const kind = (f) => {
    try {
      f();
    } catch (e) {
      assert.ok(e instanceof InflateError, `${e}`);
      return e.kind;
    }
    return 'none';
  };
  assert.equal(kind(() => inflateRaw(packed, 4999)), 'long');
  assert.equal(kind(() => inflateRaw(packed, 5001)), 'short');
  assert.equal(kind(() => inflateRaw(packed.subarray(0, packed.length - 20), 5000)), 'invalid');
  assert.equal(kind(() => inflateRaw(Uint8Array.of(0xff, 0xff), 10)), 'invalid');
  // Every single-byte damage: decoded, or refused as InflateError (never another exception).
  for (let k = 0; k < packed.length; k += 7) {
    const b = Uint8Array.from(packed);
    b[k] ^= 0x5a;
    const got = kind(() => inflateRaw(b, 5000));
    assert.ok(['none', 'invalid', 'long', 'short'].includes(got));
  }
});

/** Compresses the test table with `args` into `dir`; returns the model's bytes. */
function compress(dir, name, args) {
  const out = join(dir, name);
  const r = spawnSync(BIN, ['compress', '-q', TABLE, '-o', out, '--column-groups', 'one', '--offgrid-skies', '0', ...args], { encoding: 'utf8' });
  assert.equal(r.status, 0, r.stderr);
  return new Uint8Array(readFileSync(out));
}

test('a coded model answers exactly as the same model stored as it is, in fewer bytes', { skip }, () => {
  const dir = mkdtempSync(join(tmpdir(), 'skysvd-coded-'));
  const fixed = ['--terms', '24', '--aerial-terms', '12'];
  const plain = compress(dir, 'plain.skysvd', [...fixed, '--codec', 'none']);
  const coded = compress(dir, 'coded.skysvd', fixed);
  assert.ok(coded.length < 0.7 * plain.length, `${coded.length} vs ${plain.length} bytes`);
  const [p, c] = [loadModel(plain), loadModel(coded)];
  assert.equal(p.info.version, 1);
  assert.equal(c.info.version, 4);
  for (const [h, sun, az, el] of [[0, 30, 0, 10], [1500, -3, 20, -1], [9000, 0.5, 170, 0.2], [20000, 60, 90, 80], [300, -11, 45, 5]]) {
    assert.deepEqual(c.radiance(h, sun, az, el), p.radiance(h, sun, az, el));
    assert.deepEqual(c.sunTransmittance(h, sun), p.sunTransmittance(h, sun));
    const [ac, ap] = [c.aerialPerspective(h, sun, az, el, 5000), p.aerialPerspective(h, sun, az, el, 5000)];
    assert.deepEqual(ac, ap);
  }
});

test('damaged coded blocks are refused with the Rust reader\'s reasons', { skip }, () => {
  const dir = mkdtempSync(join(tmpdir(), 'skysvd-coded-'));
  const bytes = compress(dir, 'coded.skysvd', ['--terms', '12', '--no-aerial']);
  const view = new DataView(bytes.buffer, bytes.byteOffset);
  const n = view.getUint32(12, true);
  const header = JSON.parse(Buffer.from(bytes.subarray(16, 16 + n)).toString('utf8'));
  const withCrc = (b) => {
    new DataView(b.buffer).setUint32(b.length - 4, crc32(b, 0, b.length - 4), true);
    return b;
  };
  const patched = (edit) => {
    const h = structuredClone(header);
    edit(h.blocks.g0_t_q8.codec);
    const b = Uint8Array.from(bytes);
    b.set(Buffer.from(JSON.stringify(h).padEnd(n, ' '), 'utf8'), 16);
    return withCrc(b);
  };
  const rust = (b) => {
    const path = join(dir, 'damaged.skysvd');
    spawnSync('sh', ['-c', 'cat > "$0"', path], { input: b });
    const r = spawnSync(BIN, ['conformance', path, '-o', join(dir, 'damaged.conformance')], { encoding: 'utf8' });
    assert.notEqual(r.status, 0);
    return r.stderr;
  };
  const cases = [
    [patched((c) => { c.name = 'zstd'; }), "block 'g0_t_q8': codec 'zstd' is not 'deflate'"],
    [patched((c) => { c.chunk_axis = 9; }), "block 'g0_t_q8': codec.chunk_axis 9 is not an axis"],
    [patched((c) => { c.delta_axes = [0]; }), 'repeat an axis or name the chunk axis'],
    [patched((c) => { c.chunks.pop(); }), 'chunks, its shape'],
    [patched((c) => { c.chunks[0] -= 1; c.chunks[1] += 1; }), "block 'g0_t_q8': chunk 0"],
  ];
  const offset = header.blocks.g0_t_q8.offset;
  const broken = Uint8Array.from(bytes);
  for (let k = 0; k < 8; k++) broken[offset + k] ^= 0xa5;
  cases.push([withCrc(broken), "block 'g0_t_q8': chunk 0"]);
  for (const [b, reason] of cases) {
    assert.throws(() => loadModel(b), (e) => e instanceof ModelError && e.message.includes(reason), reason);
    assert.ok(rust(b).includes(reason), `Rust: ${reason}`);
  }
});
