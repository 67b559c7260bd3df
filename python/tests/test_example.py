"""examples/python/sky.py runs and writes what it says."""

import os
import subprocess
import sys

import numpy as np

EXAMPLE = os.path.join(os.path.dirname(__file__), "..", "..", "examples", "python", "sky.py")


def test_example_runs(model_path, tmp_path):
    out = subprocess.run(
        [sys.executable, EXAMPLE, model_path, str(tmp_path)], capture_output=True, text=True, check=True
    ).stdout
    assert "zenith radiance" in out and "L98" in out
    sky_map = np.load(tmp_path / "sky_map.npy")
    assert sky_map.ndim == 3 and sky_map.shape[2] == 3 and np.all(np.isfinite(sky_map))
    ppm = (tmp_path / "fisheye.ppm").read_bytes()
    assert ppm.startswith(b"P6\n256 256\n255\n") and len(ppm) == len(b"P6\n256 256\n255\n") + 256 * 256 * 3
