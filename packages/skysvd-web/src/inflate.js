// Raw DEFLATE decoding (RFC 1951) into a buffer of known size: what a version-4 model's coded
// blocks need (docs/formats.md "Coded blocks"). Synchronous, so that loadModel stays
// synchronous; the browser's DecompressionStream is asynchronous only. Canonical Huffman
// codes are decoded a bit at a time from per-length counts (as RFC 1951 3.2.2 constructs
// them): short and obviously correct, and fast enough for the few MB a model holds.

/** A stream that is not valid DEFLATE, or that does not fill exactly its `size` bytes. */
export class InflateError extends Error {
  constructor(message, kind) {
    super(message);
    this.name = 'InflateError';
    /** 'invalid', 'long' (more than `size` bytes) or 'short' (fewer). */
    this.kind = kind;
  }
}

// RFC 1951 3.2.5: lengths 3..258 (symbols 257..285) and distances 1..32768 (codes 0..29).
const LENGTH_BASE = [3, 4, 5, 6, 7, 8, 9, 10, 11, 13, 15, 17, 19, 23, 27, 31, 35, 43, 51, 59, 67, 83, 99, 115, 131, 163, 195, 227, 258];
const LENGTH_EXTRA = [0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3, 4, 4, 4, 4, 5, 5, 5, 5, 0];
const DISTANCE_BASE = [1, 2, 3, 4, 5, 7, 9, 13, 17, 25, 33, 49, 65, 97, 129, 193, 257, 385, 513, 769, 1025, 1537, 2049, 3073, 4097, 6145, 8193, 12289, 16385, 24577];
const DISTANCE_EXTRA = [0, 0, 0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 5, 5, 6, 6, 7, 7, 8, 8, 9, 9, 10, 10, 11, 11, 12, 12, 13, 13];
// 3.2.7: the order in which the code-length code's lengths are sent.
const CODE_LENGTH_ORDER = [16, 17, 18, 0, 8, 7, 9, 6, 10, 5, 11, 4, 12, 3, 13, 2, 14, 1, 15];
const MAX_BITS = 15;

const invalid = (why) => new InflateError(why, 'invalid');

/** A canonical Huffman code from its symbols' code lengths (0: unused): counts per length and the symbols in code order. */
function huffman(lengths) {
  const count = new Uint16Array(MAX_BITS + 1);
  for (const l of lengths) count[l]++;
  count[0] = 0;
  let left = 1;
  for (let len = 1; len <= MAX_BITS; len++) {
    left = 2 * left - count[len];
    if (left < 0) throw invalid('an over-subscribed Huffman code');
  }
  const offset = new Uint16Array(MAX_BITS + 2);
  for (let len = 1; len <= MAX_BITS; len++) offset[len + 1] = offset[len] + count[len];
  const symbol = new Uint16Array(lengths.length);
  for (let s = 0; s < lengths.length; s++) if (lengths[s]) symbol[offset[lengths[s]]++] = s;
  return { count, symbol };
}

const FIXED_LITERALS = huffman(Array.from({ length: 288 }, (_, s) => (s < 144 ? 8 : s < 256 ? 9 : s < 280 ? 7 : 8)));
const FIXED_DISTANCES = huffman(new Array(30).fill(5));

/**
 * Inflates the raw DEFLATE stream `input` (a Uint8Array) into exactly `size` bytes; throws
 * InflateError if the stream is invalid, or decodes to more or fewer bytes.
 */
export function inflateRaw(input, size) {
  const out = new Uint8Array(size);
  let at = 0;
  let written = 0;
  let buffer = 0;
  let held = 0;
  const bits = (n) => {
    while (held < n) {
      if (at >= input.length) throw invalid('the stream ends early');
      buffer |= input[at++] << held;
      held += 8;
    }
    const v = buffer & ((1 << n) - 1);
    buffer >>>= n;
    held -= n;
    return v;
  };
  const decode = (code) => {
    // First code of each length, codes read most significant bit first (3.1.1).
    let value = 0;
    let first = 0;
    let index = 0;
    for (let len = 1; len <= MAX_BITS; len++) {
      value |= bits(1);
      const count = code.count[len];
      if (value - first < count) return code.symbol[index + value - first];
      index += count;
      first = (first + count) << 1;
      value <<= 1;
    }
    throw invalid('a code not in its Huffman table');
  };
  const room = (n) => {
    if (written + n > size) throw new InflateError(`more than ${size} bytes`, 'long');
  };
  const codes = (literals, distances) => {
    for (;;) {
      const symbol = decode(literals);
      if (symbol < 256) {
        room(1);
        out[written++] = symbol;
      } else if (symbol === 256) {
        return;
      } else {
        const k = symbol - 257;
        if (k >= 29) throw invalid(`length symbol ${symbol}`);
        const length = LENGTH_BASE[k] + bits(LENGTH_EXTRA[k]);
        const d = decode(distances);
        if (d >= 30) throw invalid(`distance symbol ${d}`);
        const distance = DISTANCE_BASE[d] + bits(DISTANCE_EXTRA[d]);
        if (distance > written) throw invalid('a distance before the start of the output');
        room(length);
        for (let i = 0; i < length; i++, written++) out[written] = out[written - distance];
      }
    }
  };
  const dynamic = () => {
    const nLiterals = bits(5) + 257;
    const nDistances = bits(5) + 1;
    const nLengths = bits(4) + 4;
    if (nLiterals > 286 || nDistances > 30) throw invalid('too many length or distance codes');
    const lengthLengths = new Array(19).fill(0);
    for (let i = 0; i < nLengths; i++) lengthLengths[CODE_LENGTH_ORDER[i]] = bits(3);
    const lengthCode = huffman(lengthLengths);
    const lengths = [];
    while (lengths.length < nLiterals + nDistances) {
      const symbol = decode(lengthCode);
      if (symbol < 16) {
        lengths.push(symbol);
        continue;
      }
      let value = 0;
      let repeat;
      if (symbol === 16) {
        if (lengths.length === 0) throw invalid('a repeated length with none before it');
        value = lengths[lengths.length - 1];
        repeat = 3 + bits(2);
      } else if (symbol === 17) {
        repeat = 3 + bits(3);
      } else {
        repeat = 11 + bits(7);
      }
      if (lengths.length + repeat > nLiterals + nDistances) throw invalid('code lengths beyond their count');
      for (let i = 0; i < repeat; i++) lengths.push(value);
    }
    if (lengths[256] === 0) throw invalid('no end-of-block code');
    codes(huffman(lengths.slice(0, nLiterals)), huffman(lengths.slice(nLiterals)));
  };
  let last = 0;
  while (!last) {
    last = bits(1);
    const type = bits(2);
    if (type === 0) {
      buffer = 0;
      held = 0;
      if (at + 4 > input.length) throw invalid('the stream ends early');
      const length = input[at] | (input[at + 1] << 8);
      const check = input[at + 2] | (input[at + 3] << 8);
      at += 4;
      if (length !== (~check & 0xffff)) throw invalid('a stored block whose length check fails');
      if (at + length > input.length) throw invalid('the stream ends early');
      room(length);
      out.set(input.subarray(at, at + length), written);
      at += length;
      written += length;
    } else if (type === 1) {
      codes(FIXED_LITERALS, FIXED_DISTANCES);
    } else if (type === 2) {
      dynamic();
    } else {
      throw invalid('block type 3');
    }
  }
  if (written !== size) throw new InflateError(`${written} bytes`, 'short');
  return out;
}
