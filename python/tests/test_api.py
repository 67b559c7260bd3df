"""Shapes, broadcasting, units and the relations between the API's answers."""

import math

import numpy as np
import pytest

import skysvd


def test_properties(model):
    lo, hi = model.altitude_range_m
    assert 0 <= lo < hi
    s_lo, s_hi = model.sun_elevation_range_deg
    assert -90 <= s_lo < s_hi <= 90
    assert model.terms >= 1
    assert model.precision in ("q8", "f16", "f32")
    assert model.transform in ("gamma", "log", "linear")
    assert len(model.atmosphere_hash) == 16
    e, z, c = model.sky_map_shape
    assert c == 3 and e % 2 == 0 and z >= 2
    alts, suns = model.altitudes_m, model.sun_elevations_deg
    assert alts.shape == (model.altitude_count,) and suns.shape == (model.sun_elevation_count,)
    assert alts[0] == pytest.approx(lo) and alts[-1] == pytest.approx(hi)
    assert suns[0] == pytest.approx(s_lo) and suns[-1] == pytest.approx(s_hi)
    assert np.all(np.diff(alts) > 0) and np.all(np.diff(suns) > 0)
    assert 0 < model.sun_angular_radius_deg < 1
    assert model.toa_irradiance_rgb.shape == (3,) and np.all(model.toa_irradiance_rgb > 0)
    assert model.top_radius_m > model.bottom_radius_m
    assert "Model" in repr(model)


def test_sky_map_and_axes(model):
    m = model.sky_map(1500.0, 25.0)
    assert m.shape == model.sky_map_shape and m.dtype == np.float32
    elevations, azimuths = model.sky_map_axes(1500.0)
    assert elevations.shape == (m.shape[0],) and azimuths.shape == (m.shape[1],)
    assert elevations[0] == pytest.approx(-90) and elevations[-1] == pytest.approx(90)
    assert azimuths[0] == pytest.approx(0) and azimuths[-1] == pytest.approx(180)
    # Radiance at a texel's own direction is that texel (degrees in, same map).
    for j in (1, m.shape[0] // 2 + 1, m.shape[0] - 2):
        for i in (0, m.shape[1] // 3, m.shape[1] - 1):
            got = model.radiance(1500.0, 25.0, azimuths[i], elevations[j])
            np.testing.assert_allclose(got, m[j, i], rtol=1e-4, atol=1e-6)
    # Azimuth is relative to the sun and mirror-symmetric.
    np.testing.assert_allclose(model.radiance(1500, 25, -40, 10), model.radiance(1500, 25, 40, 10), rtol=1e-5)
    # Degrees, not radians: 90 degrees up is the zenith texel.
    np.testing.assert_allclose(model.radiance(1500, 25, 0, 90), m[-1, 0], rtol=1e-4, atol=1e-6)


def test_radiance_broadcasts(model):
    h = np.array([[0.0], [3000.0]])  # (2, 1)
    az = np.linspace(0, 180, 5)  # (5,)
    el = np.array([[5.0, 10, 20, 40, 80]])  # (1, 5)
    got = model.radiance(h, 30.0, az, el)
    assert got.shape == (2, 5, 3) and got.dtype == np.float32
    for a in range(2):
        for k in range(5):
            want = model.radiance(float(h[a, 0]), 30.0, float(az[k]), float(el[0, k]))
            np.testing.assert_array_equal(got[a, k], want)
    assert model.radiance(0, 30, 0, 10).shape == (3,)
    assert model.radiance([], 30, 0, 10).shape == (0, 3)


def test_grouping_matches_one_by_one(model):
    rng = np.random.default_rng(7)
    n = 300
    h = rng.choice([0.0, 500.0, 7000.0], n)
    sun = rng.choice([-5.0, 2.0, 45.0], n)
    az = rng.uniform(-360, 360, n)
    el = rng.uniform(-90, 90, n)
    got = model.radiance(h, sun, az, el)
    for k in range(0, n, 17):
        np.testing.assert_array_equal(got[k], model.radiance(h[k], sun[k], az[k], el[k]))
    # Irradiance and SH group the same way.
    normals = rng.normal(size=(n, 3))
    sun_az = rng.uniform(0, 360, n)
    e = model.irradiance(h, sun, sun_az, normals)
    sh = model.sh9(h, sun, sun_az)
    assert e.shape == (n, 3) and sh.shape == (n, 9, 3)
    for k in range(0, n, 41):
        np.testing.assert_array_equal(e[k], model.irradiance(h[k], sun[k], sun_az[k], normals[k]))
        np.testing.assert_array_equal(sh[k], model.sh9(h[k], sun[k], sun_az[k]))


def test_sun_relations(model):
    h, sun = np.array([0.0, 2000.0, 9000.0]), np.array([[1.0], [30.0]])
    t = model.sun_transmittance(h, sun)
    e = model.sun_irradiance(h, sun)
    r = model.sun_radiance(h, sun)
    assert t.shape == e.shape == r.shape == (2, 3, 3)
    assert np.all((t > 0) & (t <= 1))
    # E = T · E_toa and L0 = E / (π ρ² (1 − u/3)).
    np.testing.assert_allclose(e, t * model.toa_irradiance_rgb, rtol=1e-5)
    np.testing.assert_allclose(r * model.sun_solid_angle_sr, e, rtol=1e-5)
    # A higher sun passes more light.
    assert np.all(t[1] > t[0])


def test_lighting(model):
    up = model.irradiance(0.0, 30.0, 90.0, [0, 0, 1])
    assert up.shape == (3,) and np.all(up > 0)
    # Any length of normal; a batch of normals.
    np.testing.assert_allclose(model.irradiance(0.0, 30.0, 90.0, [0, 0, 7.5]), up, rtol=1e-6)
    normals = np.array([[0, 0, 1], [1, 0, 0], [0, -1, 0], [0, 0, -1]], dtype=float)
    e = model.irradiance(0.0, 30.0, 90.0, normals)
    assert e.shape == (4, 3)
    # Sun in the east: an east-facing wall gets more sky light than a west-facing one.
    assert np.all(model.irradiance(0, 30, 90, [1, 0, 0]) > model.irradiance(0, 30, 90, [-1, 0, 0]))
    sh = model.sh9(0.0, 30.0, 90.0)
    assert sh.shape == (9, 3) and sh.dtype == np.float32
    # The SH estimate approximates the exact integral (a smooth daytime sky: within 15 %).
    est = skysvd.sh9_irradiance(sh, normals[:1])
    assert est.shape == (1, 3)
    np.testing.assert_allclose(est[0], up, rtol=0.15)


def test_sh9_irradiance_of_a_uniform_sky():
    # L00 = √(4π) L for a uniform sky of radiance L: E = π L on every surface.
    L = np.array([1.0, 2.0, 0.5])
    sh = np.zeros((9, 3))
    sh[0] = math.sqrt(4 * math.pi) * L
    normals = np.array([[0, 0, 1], [3, 0, 0], [0.3, -0.4, -0.8]])
    np.testing.assert_allclose(skysvd.sh9_irradiance(sh, normals), np.tile(math.pi * L, (3, 1)), rtol=1e-6)
    # The linear band: L1 0 along z adds Â1 · Y10(n) · L10 = (2π/3) 0.488603 z L10.
    # (L00 large enough that neither side clamps at 0.)
    sh = np.zeros((9, 3))
    sh[0] = 3.0
    sh[2] = 1.0
    e_up = skysvd.sh9_irradiance(sh, [0, 0, 1])
    e_down = skysvd.sh9_irradiance(sh, [0, 0, -1])
    np.testing.assert_allclose(e_up - e_down, 2 * (2 * math.pi / 3) * 0.4886025119029199, rtol=1e-5)


def test_display_and_exposure():
    assert skysvd.display_code(0.0) == 0
    assert skysvd.display_code(float("nan")) == 0
    assert skysvd.display_code(1e9) == 255
    # 1 − e⁻¹ through sRGB: the auto-exposure white of the docs (code 208).
    assert skysvd.display_code(1.0) == 208
    codes = skysvd.display_code(np.array([[0.1, 1.0], [4.0, -1.0]]))
    assert codes.shape == (2, 2) and codes.dtype == np.uint8
    assert list(codes.ravel()) == [skysvd.display_code(v) for v in (0.1, 1.0, 4.0, -1.0)]
    assert skysvd.exposure_from_ev100(0.0) == pytest.approx(683 / 1.2)
    ev = skysvd.exposure_from_ev100([14.0, 15.0])
    assert ev.shape == (2,) and ev[0] == pytest.approx(2 * ev[1])


def test_render(model):
    frame = model.render(500.0, 20.0, 135.0, yaw_deg=135.0, pitch_deg=10.0, width=96, height=48)
    assert frame.shape == (48, 96, 3) and frame.dtype == np.uint8
    linear = model.render_linear(500.0, 20.0, 135.0, yaw_deg=135.0, pitch_deg=10.0, width=96, height=48)
    assert linear.shape == (48, 96, 3) and linear.dtype == np.float32
    # The display frame is the linear one through the display rule (auto: exposure 1/L98),
    # within the fast curve's rounding.
    exposure = 1.0 / model.l98(500.0, 20.0)
    want = skysvd.display_code(exposure * linear.astype(np.float64)).astype(int)
    assert np.abs(frame.astype(int) - want).max() <= 1
    # An EV100 exposure.
    frame = model.render(500.0, 20.0, 135.0, yaw_deg=135.0, width=96, height=48, exposure=12.0)
    want = skysvd.display_code(skysvd.exposure_from_ev100(12.0) * linear.astype(np.float64)).astype(int)
    assert np.abs(frame.astype(int) - want).max() <= 1
    # Looking at the sun shows its disc; without the disc the centre is far dimmer.
    with_sun = model.render_linear(500.0, 20.0, 135.0, yaw_deg=135.0, pitch_deg=20.0, fov_deg=2.0, width=33, height=33)
    no_sun = model.render_linear(
        500.0, 20.0, 135.0, yaw_deg=135.0, pitch_deg=20.0, fov_deg=2.0, width=33, height=33, sun_disc=False
    )
    assert with_sun[16, 16].max() > 1000 * no_sun[16, 16].max()
    fish = model.render(500.0, 20.0, 0.0, pitch_deg=90.0, fov_deg=180.0, projection="fisheye", width=40, height=20)
    assert fish.shape == (20, 40, 3)
    assert fish[0, 0].max() == 0  # outside the fisheye circle
    eq = model.render(500.0, 20.0, 0.0, projection="equirect", width=64, height=32)
    assert eq.shape == (32, 64, 3)


def test_reference_and_table_types_exist():
    assert set(skysvd.PRESETS) >= {"earth", "rayleigh"}
    assert skysvd.PAPER_MODEL_BYTES > 0
    assert issubclass(skysvd.FormatError, OSError)


def test_aerial_perspective(model):
    if not model.has_aerial:
        pytest.skip("the test model has no aerial perspective")
    azimuths, elevations, distances = model.aerial_grid
    assert model.aerial_terms >= 1 and elevations % 2 == 0 and distances >= 2
    assert "aerial" in repr(model)
    h, sun = 1500.0, 12.0
    d = np.array([0.0, 100.0, 1e3, 1e4, 1e5, 1e6, np.inf])
    ap = model.aerial_perspective(h, sun, 40.0, -2.0, d)
    inscatter, transmittance = ap  # a plain tuple too
    assert inscatter.shape == transmittance.shape == (7, 3) and inscatter.dtype == np.float32
    assert ap.inscatter is inscatter and ap.transmittance is transmittance
    # The eye: nothing scattered, everything transmitted; the whole ray: the sky itself.
    np.testing.assert_array_equal(inscatter[0], 0)
    np.testing.assert_array_equal(transmittance[0], 1)
    np.testing.assert_array_equal(inscatter[-1], model.radiance(h, sun, 40.0, -2.0))
    # Farther is more air: transmittance never rises, and falls.
    assert np.all(np.diff(transmittance, axis=0) <= 0) and np.all(transmittance[-2] < transmittance[1])
    assert np.all((transmittance > 0) & (transmittance <= 1))
    # A segment past the top of the atmosphere is the whole ray.
    up = model.aerial_perspective(h, sun, 0.0, 80.0, 1e6)
    np.testing.assert_allclose(up.inscatter, model.radiance(h, sun, 0.0, 80.0), rtol=1e-6)
    # Broadcasting and grouping by sky match one-by-one calls.
    rng = np.random.default_rng(3)
    n = 200
    hs, suns = rng.choice([0.0, 800.0, 9000.0], n), rng.choice([-4.0, 3.0, 50.0], n)
    az, el, dist = rng.uniform(-360, 360, n), rng.uniform(-90, 90, n), 10 ** rng.uniform(1, 6, n)
    batch = model.aerial_perspective(hs, suns, az, el, dist)
    for k in range(0, n, 23):
        one = model.aerial_perspective(hs[k], suns[k], az[k], el[k], dist[k])
        np.testing.assert_array_equal(batch.inscatter[k], one.inscatter)
        np.testing.assert_array_equal(batch.transmittance[k], one.transmittance)
    grid = model.aerial_perspective(np.array([[0.0], [3000.0]]), 20.0, [0.0, 90.0, 180.0], 5.0, 5e3)
    assert grid.inscatter.shape == grid.transmittance.shape == (2, 3, 3)
    assert model.aerial_perspective([], 20.0, 0.0, 5.0, 1e3).inscatter.shape == (0, 3)


def test_surface_light(model):
    if not model.has_aerial:
        pytest.skip("the test model has no aerial perspective")
    h = np.array([0.0, 1200.0, 8000.0])
    normals = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.2, -0.5, 0.8]])
    light = model.surface_light(h, 25.0, 90.0, normals)
    assert light.sun_transmittance.shape == light.sun_irradiance.shape == light.sky_irradiance.shape == (3, 3)
    # The sun's part is the model's sun at the point's own altitude.
    np.testing.assert_array_equal(light.sun_transmittance, model.sun_transmittance(h, 25.0))
    np.testing.assert_array_equal(light.sun_irradiance, model.sun_irradiance(h, 25.0))
    # The sky's part: the order-2 SH irradiance of the sky at that altitude (the model's
    # stored SH per row against the SH of the reconstructed map, within a few per cent).
    for k in range(3):
        want = skysvd.sh9_irradiance(model.sh9(h[k], 25.0, 90.0), normals[k])
        np.testing.assert_allclose(light.sky_irradiance[k], want, rtol=0.03)
    # Sun in the east: an east-facing wall gets more sky light than a west-facing one.
    east, west = model.surface_light(500.0, 25.0, 90.0, [[1, 0, 0], [-1, 0, 0]]).sky_irradiance
    assert np.all(east > west)
    # Broadcasting: altitudes (3, 1) against normals (2, 3).
    b = model.surface_light(h[:, None], 25.0, 90.0, normals[:2])
    assert b.sky_irradiance.shape == (3, 2, 3)
    one = model.surface_light(h[1], 25.0, 90.0, normals[0])
    np.testing.assert_array_equal(b.sky_irradiance[1, 0], one.sky_irradiance)
