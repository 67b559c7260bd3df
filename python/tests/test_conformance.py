"""The Python API against the runtime's conformance vectors (crates/skysvd-runtime/src/conformance.rs):
every record kind, through the public degree-based API, within the file's tolerances."""

import math
import zlib
from collections import Counter

import numpy as np

import skysvd

KINDS = ("texel", "radiance", "sun", "l98", "display", "irradiance", "sh9")


def parse(path):
    """Records as (kind, fields) in file order, header lines included."""
    with open(path) as f:
        return [(w[0], w[1:]) for w in (line.split(" ") for line in f.read().splitlines() if line.strip())]


def test_every_record_matches(model_path, vectors_path):
    records = parse(vectors_path)
    assert records[0] == ("skysvd-conformance", ["1"]), records[0]
    kind, fields = records[1]
    assert kind == "model"
    data = open(model_path, "rb").read()
    # The vectors must describe this very file.
    assert int(fields[0]) == len(data), "vectors were made for another model (size differs)"
    assert fields[1] == f"{zlib.crc32(data[:-4]):08x}", "vectors were made for another model (CRC differs)"
    model = skysvd.Model.from_bytes(data, model_path)
    assert model.terms == int(fields[2]) and model.transform == fields[3] and model.precision == fields[4]
    kind, fields = records[2]
    assert kind == "tolerance"
    rel, absolute, codes = float(fields[0]), float(fields[1]), int(fields[2])

    failures, checked = [], Counter()

    def close(what, got, want):
        got, want = np.asarray(got, dtype=np.float64), np.asarray(want, dtype=np.float64)
        bad = np.abs(got - want) > rel * np.abs(want) + absolute
        if bad.any():
            failures.append(f"{what}: got {got.tolist()} want {want.tolist()}")

    case = None
    sky_map = None
    for kind, f in records[3:]:
        x = [float(v) for v in f]
        if kind == "case":
            h, sun_deg, sun_az_deg = x[0], math.degrees(x[1]), math.degrees(x[2])
            case = f"case {' '.join(f)}"
            sky_map = model.sky_map(h, sun_deg)
            continue
        assert case is not None, f"{kind} record before any case"
        checked[kind] += 1
        if kind == "texel":
            j, i = int(f[0]), int(f[1])
            close(f"{case} texel {j} {i}", sky_map[j, i], x[2:5])
        elif kind == "radiance":
            got = model.radiance(h, sun_deg, math.degrees(x[0]), math.degrees(x[1]))
            assert got.shape == (3,) and got.dtype == np.float32
            close(f"{case} radiance {f[0]} {f[1]}", got, x[2:5])
        elif kind == "sun":
            close(f"{case} sun radiance", model.sun_radiance(h, sun_deg), x[0:3])
            close(f"{case} sun irradiance", model.sun_irradiance(h, sun_deg), x[3:6])
            close(f"{case} sun transmittance", model.sun_transmittance(h, sun_deg), x[6:9])
        elif kind == "l98":
            got = model.l98(h, sun_deg)
            assert isinstance(got, float)
            close(f"{case} l98", got, x[0])
        elif kind == "display":
            exposure = x[0]
            radiance = model.radiance(h, sun_deg, math.degrees(x[1]), math.degrees(x[2]))
            got = np.asarray(skysvd.display_code(exposure * radiance.astype(np.float64)), dtype=int)
            want = np.asarray(x[3:6], dtype=int)
            if (np.abs(got - want) > codes).any():
                failures.append(f"{case} display {' '.join(f[:3])}: got {got.tolist()} want {want.tolist()}")
        elif kind == "irradiance":
            got = model.irradiance(h, sun_deg, sun_az_deg, x[0:3])
            close(f"{case} irradiance {' '.join(f[:3])}", got, x[3:6])
        elif kind == "sh9":
            k = int(f[0])
            close(f"{case} sh9 {k}", model.sh9(h, sun_deg, sun_az_deg)[k], x[1:4])
        else:
            failures.append(f"unknown record kind {kind}")
    assert not failures, f"{len(failures)} mismatches, first: " + "; ".join(failures[:8])
    # Every kind was present and checked (an empty or partial file must not pass).
    for kind in KINDS:
        assert checked[kind] > 0, f"no {kind} records in {vectors_path}"


def test_batched_queries_match_the_vectors(model_path, vectors_path):
    """The same radiance records answered in one broadcast call (grouped by sky inside)."""
    records = parse(vectors_path)
    rel, absolute = float(records[2][1][0]), float(records[2][1][1])
    rows, want = [], []
    for kind, f in records[3:]:
        x = [float(v) for v in f]
        if kind == "case":
            h, sun = x[0], math.degrees(x[1])
        elif kind == "radiance":
            rows.append((h, sun, math.degrees(x[0]), math.degrees(x[1])))
            want.append(x[2:5])
    assert rows
    a = np.array(rows)
    rng = np.random.default_rng(1)
    perm = rng.permutation(len(a))  # interleave skies so grouping has work to do
    got = skysvd.Model.load(model_path).radiance(a[perm, 0], a[perm, 1], a[perm, 2], a[perm, 3])
    want = np.array(want)[perm]
    assert got.shape == (len(a), 3)
    np.testing.assert_array_less(np.abs(got - want), rel * np.abs(want) + absolute + 1e-30)
