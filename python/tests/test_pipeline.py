"""The offline side on a tiny grid: bake → table → compress → model (its aerial perspective
included), and the reference sky and segments against both. Takes a few seconds (Rayleigh air,
two scattering orders)."""

import csv
import io
import os
import subprocess

import numpy as np
import pytest

import skysvd

ATMOSPHERE, ORDERS = "rayleigh", 2


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    d = tmp_path_factory.mktemp("pipeline")
    table_path, model_path = d / "tiny.skytable", d / "tiny.skysvd"
    bake = skysvd.bake(table_path, ATMOSPHERE, orders=ORDERS, altitudes=3, sun_elevations=4, sky_map=(8, 8))
    report = skysvd.compress(table_path, model_path, offgrid_skies=2, offgrid_directions=8)
    return d, bake, report, skysvd.Table.load(table_path), skysvd.Model.load(model_path)


@pytest.fixture(scope="module")
def reference():
    return skysvd.Reference(ATMOSPHERE, orders=ORDERS)


def test_bake_report_and_table(baked):
    d, bake, _, table, _ = baked
    assert bake["path"] == str(d / "tiny.skytable")
    assert bake["bytes"] == os.path.getsize(bake["path"])
    assert bake["atmosphere"] == ATMOSPHERE and bake["channels"] == ["r", "g", "b"]
    assert bake["entries"] == 3 * 4 * 8 * 8 * 3
    assert bake["radiance_max"] > 0 and bake["solve_s"] > 0
    # The aerial perspective is baked by default, on the CLI's default grid.
    a = bake["aerial"]
    assert (a["azimuths"], a["elevations"], a["distances"]) == skysvd.DEFAULT_AERIAL_GRID == (16, 64, 16)
    assert a["fractions"] == 3 * 4 * 16 * 64 * 15 * 3
    assert table.radiance.shape == (3, 4, 8, 8, 3) and table.radiance.dtype == np.float32
    assert table.sun_transmittance.shape == (3, 4, 3)
    assert table.channels == ["r", "g", "b"] and table.atmosphere_name == ATMOSPHERE
    assert "rayleigh" in table.atmosphere_toml.lower()
    np.testing.assert_allclose(table.sun_elevations_deg[[0, -1]], [-12, 90])
    np.testing.assert_allclose(table.altitudes_m[[0, -1]], [0, 20000])


def test_compress_report(baked):
    d, _, report, _, model = baked
    assert report["terms"] == model.terms >= 1
    assert report["bytes"] == os.path.getsize(d / "tiny.skysvd")
    assert report["precision"] == "q8" and report["transform"] == "gamma"
    # One curve per column group; the chosen model is the point of each at its own terms.
    groups = model.column_groups
    assert len(report["curves"]) == len(groups) and sum(g[2] for g in groups) == model.terms
    assert report["errors"]["group_terms"] == [g[2] for g in groups]
    for g, curve in enumerate(report["curves"]):
        at_choice = [e for e in curve if e["group_terms"][g] == groups[g][2]]
        assert at_choice and at_choice[-1]["fixed_max_code_error"] == report["errors"]["fixed_max_code_error"]
    e = report["errors"]
    met = e["fixed_max_code_error"] < 1.0 and e["adaptive_max_code_error"] < 2.0 and e["adaptive_p999_code_error"] < 0.5
    assert report["met_target"] == met
    off = report["offgrid"]
    assert off["skies"] == 2 and off["directions_per_sky"] == 8 and off["relative_rms_error"] >= 0
    a = report["aerial"]
    assert a["terms"] == model.aerial_terms >= 1 and 0 < a["bytes"] < report["bytes"]
    assert a["grid_max_code_error"] >= a["grid_p999_code_error"] >= 0
    assert a["reference"]["segments"] > 0 and a["reference"]["transmittance_max_abs_error"] >= 0
    assert model.aerial_grid == skysvd.DEFAULT_AERIAL_GRID


def test_model_reproduces_the_table(baked):
    _, _, _, table, model = baked
    assert model.atmosphere_name == ATMOSPHERE
    np.testing.assert_allclose(model.altitudes_m, table.altitudes_m)
    np.testing.assert_allclose(model.sun_elevations_deg, table.sun_elevations_deg)
    worst = 0
    for i, h in enumerate(table.altitudes_m):
        for j, s in enumerate(table.sun_elevations_deg):
            want, got = table.radiance[i, j].astype(np.float64), model.sky_map(h, s).astype(np.float64)
            k = 1.0 / model.l98(h, s)  # the sky's own auto exposure
            codes = np.abs(skysvd.display_code(k * got).astype(int) - skysvd.display_code(k * want).astype(int))
            worst = max(worst, int(codes.max()))
    assert worst <= 2, f"model differs from the table by {worst} display codes at a grid sky"
    # Sun transmittance is stored too (f16).
    np.testing.assert_allclose(
        model.sun_transmittance(table.altitudes_m[:, None], table.sun_elevations_deg[None, :]),
        table.sun_transmittance,
        rtol=2e-3,
        atol=1e-4,
    )


def test_reference_agrees_with_the_table(baked, reference):
    _, _, _, table, model = baked
    assert reference.atmosphere_name == ATMOSPHERE and reference.scattering_orders == ORDERS
    for i in (0, 2):
        h = table.altitudes_m[i]
        elevations, azimuths = model.sky_map_axes(h)
        rows = np.arange(4, 8)  # above the horizon
        # Sun rows and columns where the bake integrates orders >= 2 (not interpolated).
        for j in (2, 3):
            cols = np.array([0, 2, 4, 6, 7])
            got = reference.radiance(h, table.sun_elevations_deg[j], azimuths[cols][None, :], elevations[rows][:, None])
            assert got.shape == (4, 5, 3) and got.dtype == np.float64
            want = table.radiance[i, j][rows][:, cols]
            np.testing.assert_allclose(got, want, rtol=0.01)


def test_model_aerial_perspective_agrees_with_the_reference(baked, reference):
    """The model's segments against the physical path at grid skies and sky-map directions:
    a check of the binding's units and frames (degrees, relative azimuths, metres), loose
    enough for the tiny grid's interpolation."""
    _, _, _, table, model = baked
    for i in (0, 2):
        h = table.altitudes_m[i]
        elevations, azimuths = model.sky_map_axes(h)
        el, az = elevations[[1, 3, 5, 6]][:, None], azimuths[[0, 3, 7]][None, :]
        for sun in table.sun_elevations_deg[[2, 3]]:
            got = model.aerial_perspective(h, sun, az, el, 50e3)
            want = reference.aerial_perspective(h, sun, az, el, 50e3)
            np.testing.assert_allclose(got.inscatter, want.inscatter, rtol=0.1)
            for d in (5e3, 50e3):
                got = model.aerial_perspective(h, sun, az, el, d)
                want = reference.aerial_perspective(h, sun, az, el, d)
                np.testing.assert_allclose(got.transmittance, want.transmittance, atol=0.01)


def test_reference_segments(reference):
    h, sun, az, el = 1000.0, 15.0, 60.0, np.array([-3.0, 1.0, 30.0])[:, None]
    d = np.array([0.0, 300.0, 3e3, 3e4, 3e5, np.inf])
    inscatter, transmittance = reference.aerial_perspective(h, sun, az, el, d)
    assert inscatter.shape == transmittance.shape == (3, 6, 3) and inscatter.dtype == np.float64
    # The eye, and the whole ray (the sky's radiance, the same integral).
    assert np.all(inscatter[:, 0] == 0) and np.all(transmittance[:, 0] == 1)
    np.testing.assert_allclose(inscatter[:, -1], reference.radiance(h, sun, az, el[:, 0]), rtol=1e-12)
    # More air: more in-scatter, less transmittance.
    assert np.all(np.diff(inscatter, axis=1) >= 0) and np.all(np.diff(transmittance, axis=1) <= 0)
    spectral = reference.aerial_perspective(h, sun, az, 10.0, 2e4, wavelengths_nm=[450.0, 650.0])
    assert spectral.inscatter.shape == spectral.transmittance.shape == (2,)
    # Rayleigh air: blue scatters more and passes less.
    assert spectral.inscatter[0] > spectral.inscatter[1] and spectral.transmittance[0] < spectral.transmittance[1]
    for bad in (-1.0, float("nan")):
        with pytest.raises(ValueError, match="distance_m"):
            reference.aerial_perspective(h, sun, az, 10.0, bad)
    with pytest.raises(ValueError, match="altitude"):
        reference.aerial_perspective(-5.0, sun, az, 10.0, 1e3)


def test_reference_spectral_and_sun(reference):
    rgb = reference.radiance(0.0, 30.0, [0.0, 90.0], 45.0)
    assert rgb.shape == (2, 3) and np.all(rgb > 0)
    spectral = reference.radiance(0.0, 30.0, [0.0, 90.0], 45.0, wavelengths_nm=[450.0, 550.0])
    assert spectral.shape == (2, 2)
    # Rayleigh sky: bluer than green; the requested order is kept.
    assert np.all(spectral[:, 0] > spectral[:, 1])
    swapped = reference.radiance(0.0, 30.0, [0.0, 90.0], 45.0, wavelengths_nm=[550.0, 450.0])
    np.testing.assert_array_equal(swapped, spectral[:, ::-1])
    sun = reference.sun_radiance([0.0, 10000.0], [30.0, 30.0])
    assert sun.shape == (2, 3) and np.all(sun[1] > sun[0])
    # Seen from the ground, a sun below the horizon is hidden.
    assert np.all(reference.sun_radiance(0.0, -5.0) == 0)
    assert reference.sun_radiance(0.0, 30.0, wavelengths_nm=[500.0]).shape == (1,)
    for bad in (dict(altitude_m=-5.0), dict(altitude_m=1e7), dict(sun_elevation_deg=-40.0), dict(view_elevation_deg=95.0)):
        args = dict(altitude_m=0.0, sun_elevation_deg=30.0, view_azimuth_deg=0.0, view_elevation_deg=10.0)
        args.update(bad)
        with pytest.raises(ValueError, match=next(iter(bad)).split("_")[0]):
            reference.radiance(**args)
    with pytest.raises(ValueError, match="360-830"):
        reference.radiance(0.0, 30.0, 0.0, 10.0, wavelengths_nm=[300.0])
    with pytest.raises(ValueError, match="empty"):
        reference.radiance(0.0, 30.0, 0.0, 10.0, wavelengths_nm=[])


def test_reference_matches_skysvd_query(reference):
    """Same numbers as the command line, where the CLI binary is at hand (SKYSVD_BIN)."""
    exe = os.environ.get("SKYSVD_BIN")
    if not exe:
        pytest.skip("SKYSVD_BIN is not set (scripts/test-python.sh sets it when target/release/skysvd exists)")
    rows = [(0.0, 30.0, 0.0, 45.0), (3000.0, 2.5, 170.0, 5.0), (12000.0, -8.0, -60.0, -20.0)]
    text = "altitude_m,sun_elevation_deg,view_azimuth_deg,view_elevation_deg\n" + "".join(
        ",".join(map(str, r)) + "\n" for r in rows
    )
    for wavelengths in (None, [440.0, 610.0]):
        cmd = [exe, "query", "-q", "--atmosphere", ATMOSPHERE, "--orders", str(ORDERS)]
        if wavelengths:
            cmd += ["--wavelengths", ",".join(map(str, wavelengths))]
        out = subprocess.run(cmd, input=text, capture_output=True, text=True, check=True).stdout
        table = list(csv.reader(io.StringIO(out)))[1:]
        a = np.array(rows)
        got = reference.radiance(a[:, 0], a[:, 1], a[:, 2], a[:, 3], wavelengths_nm=wavelengths)
        ncols = 3 if wavelengths is None else len(wavelengths)
        want = np.array([[float(v) for v in r[4 : 4 + ncols]] for r in table])
        np.testing.assert_allclose(got, want, rtol=1e-6)  # the CLI prints 7 significant digits
    # Segments: a distance_m column (empty: the whole ray).
    segments = [(0.0, 30.0, 0.0, 2.0, 5000.0), (3000.0, 2.5, 170.0, -4.0, 40000.0), (9000.0, 20.0, 90.0, 10.0, None)]
    text = "altitude_m,sun_elevation_deg,view_azimuth_deg,view_elevation_deg,distance_m\n" + "".join(
        ",".join("" if v is None else str(v) for v in r) + "\n" for r in segments
    )
    a = np.array([[np.inf if v is None else v for v in r] for r in segments])
    for wavelengths in (None, [440.0, 610.0]):
        cmd = [exe, "query", "-q", "--atmosphere", ATMOSPHERE, "--orders", str(ORDERS)]
        if wavelengths:
            cmd += ["--wavelengths", ",".join(map(str, wavelengths))]
        out = subprocess.run(cmd, input=text, capture_output=True, text=True, check=True).stdout
        table = np.array([[float(v) for v in r[5:]] for r in list(csv.reader(io.StringIO(out)))[1:]])
        got = reference.aerial_perspective(*a.T, wavelengths_nm=wavelengths)
        k = 3 if wavelengths is None else len(wavelengths)
        luminance = 1 if wavelengths is None else 0  # r, g, b, luminance, then the transmittance
        np.testing.assert_allclose(got.inscatter, table[:, :k], rtol=1e-6)
        np.testing.assert_allclose(got.transmittance, table[:, k + luminance :], rtol=1e-6)


def test_compress_options(baked, tmp_path):
    d, _, _, _, _ = baked
    out = tmp_path / "three.skysvd"
    r = skysvd.compress(d / "tiny.skytable", out, terms=3, precision="f32", transform="log", offgrid_skies=0)
    assert r["terms"] == 3 and r["precision"] == "f32" and r["transform"] == "log" and r["offgrid"] is None
    m = skysvd.Model.load(out)
    assert (m.terms, m.precision, m.transform) == (3, "f32", "log")
    with pytest.raises(ValueError, match="max bytes"):
        skysvd.compress(d / "tiny.skytable", out, max_bytes=100, offgrid_skies=0)
    with pytest.raises(ValueError, match="precision"):
        skysvd.compress(d / "tiny.skytable", out, precision="f8", offgrid_skies=0)
    with pytest.raises(ValueError, match="max error"):
        skysvd.compress(d / "tiny.skytable", out, max_error_codes=-1, offgrid_skies=0)
    with pytest.raises(ValueError, match="terms"):
        skysvd.compress(d / "tiny.skytable", out, terms=0, offgrid_skies=0)
    # The aerial perspective: a term count, or left out.
    r = skysvd.compress(d / "tiny.skytable", out, aerial_terms=3, offgrid_skies=0)
    assert r["aerial"]["terms"] == 3 and r["aerial"]["reference"] is None
    assert skysvd.Model.load(out).aerial_terms == 3
    r = skysvd.compress(d / "tiny.skytable", out, aerial=False, offgrid_skies=0)
    assert r["aerial"] is None
    plain = skysvd.Model.load(out)
    assert not plain.has_aerial and plain.aerial_grid is None and plain.aerial_terms is None
    with pytest.raises(ValueError, match="no aerial perspective"):
        plain.aerial_perspective(0.0, 10.0, 0.0, 5.0, 1e3)
    with pytest.raises(ValueError, match="no aerial perspective"):
        plain.surface_light(0.0, 10.0, 0.0, [0, 0, 1])
    with pytest.raises(ValueError, match="aerial_terms"):
        skysvd.compress(d / "tiny.skytable", out, aerial_terms=0, offgrid_skies=0)
    # A table is not a model, and a model is not a table.
    with pytest.raises(skysvd.FormatError):
        skysvd.Model.load(d / "tiny.skytable")
    with pytest.raises(skysvd.FormatError):
        skysvd.compress(out, tmp_path / "x.skysvd", offgrid_skies=0)


def test_conditions_bake_a_family_that_interpolates(tmp_path):
    # Two shards of the Rayleigh air over a black and a white ground, compressed together.
    paths = []
    for albedo in (1.0, 0.0):
        p = tmp_path / f"albedo{albedo}.skytable"
        skysvd.bake(p, ATMOSPHERE, orders=ORDERS, altitudes=3, sun_elevations=4, sky_map=(8, 8),
                    aerial_grid=None, ground_albedo=albedo)
        paths.append(p)
    family_path = tmp_path / "family.skysvd"
    report = skysvd.compress(paths, family_path, offgrid_skies=2, offgrid_directions=8)
    assert report["bytes"] == os.path.getsize(family_path)
    family = skysvd.Model.load(family_path)
    assert family.condition_axes == {"ground_albedo": [0.0, 1.0]}
    assert family.conditions["ground_albedo"] == 1.0  # the first table's
    radiance = lambda m: m.radiance(500.0, 20.0, 90.0, 10.0)
    dark, mid = family.with_conditions(ground_albedo=0.0), family.with_conditions(ground_albedo=0.5)
    assert family.conditions["ground_albedo"] == 1.0  # unchanged
    assert mid.conditions["ground_albedo"] == 0.5
    assert np.all(radiance(dark) < radiance(mid)) and np.all(radiance(mid) < radiance(family))
    # Clamped at the ends; a condition the family does not vary is refused, naming both.
    assert family.with_conditions(ground_albedo=7.0).conditions["ground_albedo"] == 1.0
    with pytest.raises(ValueError, match="varying only ground_albedo"):
        family.with_conditions(visibility_km=20.0)
    # The reference under the same condition against the family's sky map at a baked sky and
    # texel (the tiny table's interpolation between them is far coarser than the family's).
    ref = skysvd.Reference(ATMOSPHERE, orders=ORDERS, ground_albedo=0.0)
    sun = float(dark.sun_elevations_deg[2])
    elevations, azimuths = dark.sky_map_axes(0.0)
    texel = dark.sky_map(0.0, sun)[5, 3]
    np.testing.assert_allclose(ref.radiance(0.0, sun, azimuths[3], elevations[5]), texel, rtol=0.01)
    with pytest.raises(ValueError, match="ground_albedo"):
        skysvd.Reference(ATMOSPHERE, orders=ORDERS, ground_albedo=2.0)
    with pytest.raises(ValueError, match="no aerosol"):
        skysvd.bake(tmp_path / "x.skytable", ATMOSPHERE, orders=1, altitudes=2, sun_elevations=2,
                    sky_map=(8, 8), visibility_km=20.0)
    assert not (tmp_path / "x.skytable").exists()
