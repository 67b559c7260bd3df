"""Bad input raises ValueError, file problems OSError (FormatError for malformed files), with
the library's message; nothing panics."""

import numpy as np
import pytest

import skysvd


def test_missing_file(tmp_path):
    path = tmp_path / "nowhere.skysvd"
    with pytest.raises(FileNotFoundError) as e:
        skysvd.Model.load(path)
    assert e.value.filename == str(path)
    with pytest.raises(FileNotFoundError):
        skysvd.Table.load(path)
    with pytest.raises(FileNotFoundError):
        skysvd.compress(path, tmp_path / "out.skysvd", offgrid_skies=0)


def test_truncated_and_foreign_files(model_path, tmp_path):
    data = open(model_path, "rb").read()
    cut = tmp_path / "cut.skysvd"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(skysvd.FormatError, match="truncated") as e:
        skysvd.Model.load(cut)
    assert isinstance(e.value, OSError)
    assert str(cut) in str(e.value)
    with pytest.raises(OSError, match="truncated"):
        skysvd.Model.from_bytes(data[:10], "ten bytes")
    with pytest.raises(skysvd.FormatError, match="my-name"):
        skysvd.Model.from_bytes(b"not a model at all, clearly" * 4, "my-name")
    # A flipped byte in the payload fails the checksum.
    bad = bytearray(data)
    bad[-100] ^= 0xFF
    with pytest.raises(skysvd.FormatError):
        skysvd.Model.from_bytes(bytes(bad))
    # A model is not a table.
    with pytest.raises(skysvd.FormatError):
        skysvd.Table.load(model_path)


def test_non_finite_inputs(model):
    for bad in (float("nan"), float("inf")):
        with pytest.raises(ValueError, match="altitude_m"):
            model.radiance(bad, 10, 0, 10)
        with pytest.raises(ValueError, match="view_elevation_deg"):
            model.radiance(0, 10, 0, [10, bad])
        with pytest.raises(ValueError, match="sun_elevation_deg"):
            model.sky_map(0, bad)
        with pytest.raises(ValueError):
            model.sun_radiance(0, bad)
        with pytest.raises(ValueError, match="normal"):
            model.irradiance(0, 10, 0, [0, bad, 1])
        with pytest.raises(ValueError):
            model.sh9(0, 10, bad)
        with pytest.raises(ValueError):
            model.l98(bad, 10)
        with pytest.raises(ValueError):
            skysvd.exposure_from_ev100(bad)
        with pytest.raises(ValueError):
            model.render(0, 10, yaw_deg=bad, width=8, height=8)
    with pytest.raises(ValueError, match="numbers"):
        model.radiance("high", 10, 0, 10)


def test_shapes(model):
    with pytest.raises(ValueError, match="broadcast"):
        model.radiance([0, 1000], 10, [0, 1, 2], 10)
    with pytest.raises(ValueError, match=r"\(\.\.\., 3\)"):
        model.irradiance(0, 10, 0, [0, 1])
    with pytest.raises(ValueError, match=r"\(\.\.\., 3\)"):
        model.irradiance(0, 10, 0, 1.0)
    with pytest.raises(ValueError, match="zero length"):
        model.irradiance(0, 10, 0, [[0, 0, 1], [0, 0, 0]])
    with pytest.raises(ValueError, match=r"\(9, 3\)"):
        skysvd.sh9_irradiance(np.zeros((3, 9)), [0, 0, 1])
    with pytest.raises(ValueError, match="single number"):
        model.sky_map([0, 1], 10)


def test_render_arguments(model):
    with pytest.raises(ValueError, match="projection"):
        model.render(0, 10, projection="cylinder", width=8, height=8)
    with pytest.raises(ValueError, match="image size"):
        model.render(0, 10, width=0, height=8)
    with pytest.raises(ValueError, match="image size"):
        model.render_linear(0, 10, width=-3, height=8)
    with pytest.raises(ValueError, match="field of view"):
        model.render(0, 10, fov_deg=200, width=8, height=8)
    with pytest.raises(ValueError, match="pitch"):
        model.render(0, 10, pitch_deg=120, width=8, height=8)
    with pytest.raises(ValueError, match="exposure"):
        model.render(0, 10, exposure="bright", width=8, height=8)
    with pytest.raises(TypeError):
        model.render(0, 10, width=8.5, height=8)


def test_solver_arguments(tmp_path):
    out = tmp_path / "t.skytable"
    with pytest.raises(ValueError, match="even"):
        skysvd.bake(out, "rayleigh", orders=1, altitudes=2, sun_elevations=2, sky_map=(8, 7))
    with pytest.raises(ValueError, match="2..=4096"):
        skysvd.bake(out, "rayleigh", orders=1, altitudes=1, sun_elevations=2, sky_map=(8, 8))
    with pytest.raises(ValueError, match="sun elevations"):
        skysvd.bake(out, "rayleigh", orders=1, altitudes=2, sun_elevations=2, sky_map=(8, 8), sun_min_deg=-30)
    with pytest.raises(ValueError, match="preset"):
        skysvd.bake(out, "venus", altitudes=2, sun_elevations=2, sky_map=(8, 8))
    with pytest.raises(ValueError, match="max_scattering_order"):
        skysvd.bake(out, "rayleigh", orders=500, altitudes=2, sun_elevations=2, sky_map=(8, 8))
    with pytest.raises(ValueError, match="channels"):
        skysvd.bake(out, "rayleigh", orders=1, altitudes=2, sun_elevations=2, sky_map=(8, 8), channels="cmyk")
    with pytest.raises(ValueError, match="sky_map"):
        skysvd.bake(out, "rayleigh", sky_map=64)
    with pytest.raises(ValueError, match="altitudes"):
        skysvd.bake(out, "rayleigh", altitudes=-1)
    with pytest.raises(FileNotFoundError):
        skysvd.Reference(tmp_path / "missing.toml")
    assert not out.exists()


def test_aerial_arguments(model):
    if not model.has_aerial:
        pytest.skip("the test model has no aerial perspective")
    for bad in (float("nan"), -1.0):
        with pytest.raises(ValueError, match="distance_m"):
            model.aerial_perspective(0, 10, 0, 10, bad)
    with pytest.raises(ValueError, match=r"distance_m\[1\]"):
        model.aerial_perspective(0, 10, 0, 10, [5.0, -2.0])
    with pytest.raises(ValueError, match="altitude_m"):
        model.aerial_perspective(float("inf"), 10, 0, 10, 1e3)
    with pytest.raises(ValueError, match="broadcast"):
        model.aerial_perspective(0, 10, [0, 1, 2], 10, [1e3, 2e3])
    with pytest.raises(ValueError, match=r"\(\.\.\., 3\)"):
        model.surface_light(0, 10, 0, [0, 1])
    with pytest.raises(ValueError, match="sun_azimuth_deg"):
        model.surface_light(0, 10, float("nan"), [0, 0, 1])


def test_aerial_grid_arguments(tmp_path):
    out = tmp_path / "t.skytable"
    small = dict(orders=1, altitudes=2, sun_elevations=2, sky_map=(8, 8))
    with pytest.raises(ValueError, match="even"):
        skysvd.bake(out, "rayleigh", aerial_grid=(16, 31, 16), **small)
    with pytest.raises(ValueError, match="2..=256"):
        skysvd.bake(out, "rayleigh", aerial_grid=(1, 32, 16), **small)
    with pytest.raises(ValueError, match="aerial_grid"):
        skysvd.bake(out, "rayleigh", aerial_grid=(16, 32), **small)
    with pytest.raises(ValueError, match="aerial_grid distances"):
        skysvd.bake(out, "rayleigh", aerial_grid=(16, 32, -1), **small)
    assert not out.exists()
