"""The Python API against the runtime's conformance vectors (crates/skysvd-runtime/src/conformance.rs):
every record kind, through the public degree-based API, within the file's tolerances. The
aerial perspective's `aerial` and `surface` records are required of a model that has one and
refused for a model that has none."""

import math
import zlib
from collections import Counter

import numpy as np

import skysvd

KINDS = ("texel", "radiance", "sun", "l98", "display", "irradiance", "sh9")
AERIAL_KINDS = ("aerial", "surface")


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
        elif kind == "aerial" and model.has_aerial:
            ap = model.aerial_perspective(h, sun_deg, math.degrees(x[0]), math.degrees(x[1]), x[2])
            assert ap.inscatter.shape == ap.transmittance.shape == (3,) and ap.inscatter.dtype == np.float32
            close(f"{case} aerial {' '.join(f[:3])} inscatter", ap.inscatter, x[3:6])
            close(f"{case} aerial {' '.join(f[:3])} transmittance", ap.transmittance, x[6:9])
        elif kind == "surface" and model.has_aerial:
            light = model.surface_light(x[0], math.degrees(x[1]), sun_az_deg, x[2:5])
            what = f"{case} surface {' '.join(f[:5])}"
            close(f"{what} sun transmittance", light.sun_transmittance, x[5:8])
            close(f"{what} sun irradiance", light.sun_irradiance, x[8:11])
            close(f"{what} sky irradiance", light.sky_irradiance, x[11:14])
        elif kind in AERIAL_KINDS:
            failures.append(f"{kind} record for a model without an aerial perspective")
        else:
            failures.append(f"unknown record kind {kind}")
    assert not failures, f"{len(failures)} mismatches, first: " + "; ".join(failures[:8])
    # Every kind was present and checked (an empty or partial file must not pass).
    for kind in KINDS + (AERIAL_KINDS if model.has_aerial else ()):
        assert checked[kind] > 0, f"no {kind} records in {vectors_path}"


def test_batched_queries_match_the_vectors(model_path, vectors_path):
    """The same radiance records (and aerial ones, for a model with an aerial perspective)
    answered in one broadcast call each, grouped by sky inside."""
    records = parse(vectors_path)
    rel, absolute = float(records[2][1][0]), float(records[2][1][1])
    rows = {"radiance": [], "aerial": []}
    want = {"radiance": [], "aerial": []}
    for kind, f in records[3:]:
        x = [float(v) for v in f]
        if kind == "case":
            h, sun = x[0], math.degrees(x[1])
        elif kind == "radiance":
            rows[kind].append((h, sun, math.degrees(x[0]), math.degrees(x[1])))
            want[kind].append(x[2:5])
        elif kind == "aerial":
            rows[kind].append((h, sun, math.degrees(x[0]), math.degrees(x[1]), x[2]))
            want[kind].append(x[3:9])
    model = skysvd.Model.load(model_path)
    assert rows["radiance"], f"no radiance records in {vectors_path}"
    assert (len(rows["aerial"]) > 0) == model.has_aerial, f"aerial records of {vectors_path} do not fit the model"
    rng = np.random.default_rng(1)
    for kind in ("radiance", "aerial") if model.has_aerial else ("radiance",):
        a = np.array(rows[kind])
        perm = rng.permutation(len(a))  # interleave skies so grouping has work to do
        columns = [a[perm, i] for i in range(a.shape[1])]
        if kind == "radiance":
            got = model.radiance(*columns)
        else:
            got = np.concatenate(model.aerial_perspective(*columns), axis=-1)
        expected = np.array(want[kind])[perm]
        assert got.shape == expected.shape
        np.testing.assert_array_less(np.abs(got - expected), rel * np.abs(expected) + absolute + 1e-30)
