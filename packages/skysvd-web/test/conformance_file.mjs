// conformance_file.mjs — parser of the conformance vectors (crates/skysvd-runtime/src/
// conformance.rs): header records `skysvd-conformance 1`, `model <bytes> <crc> <terms>
// <transform> <precision>`, `tolerance <relative> <absolute> <codes>`, then `case <altitude_m>
// <sun_elevation_rad> <sun_azimuth_rad>` lines, each followed by its records. Shared by the
// Node and browser conformance tests.

/** Parses the text; throws on a malformed file (so a test fails rather than checks nothing). */
export function parseConformance(text) {
  const out = { model: null, tolerance: null, cases: [] };
  let version = null;
  let current = null;
  text.split('\n').forEach((raw, i) => {
    const line = raw.trim();
    if (!line) return;
    const [kind, ...fields] = line.split(' ');
    const numbers = fields.map(Number);
    const where = `line ${i + 1}`;
    if (kind === 'skysvd-conformance') {
      version = numbers[0];
    } else if (kind === 'model') {
      out.model = { bytes: numbers[0], crc: fields[1], terms: numbers[2], transform: fields[3], precision: fields[4] };
    } else if (kind === 'tolerance') {
      out.tolerance = { relative: numbers[0], absolute: numbers[1], codes: numbers[2] };
    } else if (kind === 'case') {
      current = { line: where, altitude_m: numbers[0], sun_elevation_rad: numbers[1], sun_azimuth_rad: numbers[2], records: [] };
      out.cases.push(current);
    } else {
      if (!current) throw new Error(`${where}: record '${kind}' before any case`);
      if (numbers.some((v) => !Number.isFinite(v))) throw new Error(`${where}: '${line}' holds a field that is not a number`);
      current.records.push({ kind, numbers, line: where });
    }
  });
  if (version !== 1) throw new Error(`not a version-1 conformance file (version ${version})`);
  if (!out.model || !out.tolerance || !out.cases.length) throw new Error('conformance file lacks its model, tolerance or cases');
  return out;
}
