#!/usr/bin/env python3
"""A tour of the skysvd Python API: load a model, query the sky, light a surface and render.

    python examples/python/sky.py MODEL.skysvd [OUTPUT_DIR]

Prints a few values and writes OUTPUT_DIR/sky_map.npy (the linear sky map, float32
[elevation][azimuth][rgb]) and OUTPUT_DIR/fisheye.ppm (an 8-bit display frame, binary PPM).
Angles are degrees; bearings clockwise from north; view azimuths relative to the sun.
"""

import os
import sys

import numpy as np

import skysvd


def write_ppm(path, frame):
    """Binary PPM (P6) of a uint8 (height, width, 3) frame: no image library needed."""
    h, w, _ = frame.shape
    with open(path, "wb") as f:
        f.write(b"P6\n%d %d\n255\n" % (w, h))
        f.write(np.ascontiguousarray(frame, dtype=np.uint8).tobytes())


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    model = skysvd.Model.load(sys.argv[1])
    out = sys.argv[2] if len(sys.argv) > 2 else "."
    os.makedirs(out, exist_ok=True)
    print(model)

    altitude_m, sun_elevation_deg, sun_azimuth_deg = 1000.0, 15.0, 120.0  # sun in the east-south-east
    zenith = model.radiance(altitude_m, sun_elevation_deg, 0.0, 90.0)
    print("zenith radiance (W m^-2 sr^-1, linear sRGB):", np.round(zenith, 4))

    # One call, many directions: a ring 10 degrees above the horizon, every 45 degrees of
    # bearing (converted to azimuths relative to the sun).
    bearings = np.arange(0.0, 360.0, 45.0)
    ring = model.radiance(altitude_m, sun_elevation_deg, bearings - sun_azimuth_deg, 10.0)
    luminance = skysvd.LUMINOUS_EFFICACY_LM_PER_W * ring @ np.array(skysvd.SRGB_LUMINANCE_WEIGHTS)
    for b, l in zip(bearings, luminance):
        print(f"  bearing {b:5.1f} deg, elevation 10 deg: {l:8.1f} cd/m^2")

    print("sun disc centre radiance:", model.sun_radiance(altitude_m, sun_elevation_deg))
    print("sun irradiance (W m^-2, facing the sun):", model.sun_irradiance(altitude_m, sun_elevation_deg))
    up = model.irradiance(altitude_m, sun_elevation_deg, sun_azimuth_deg, [0.0, 0.0, 1.0])
    sh = model.sh9(altitude_m, sun_elevation_deg, sun_azimuth_deg)
    print("sky irradiance on a horizontal surface (W m^-2):", up, "SH estimate:", skysvd.sh9_irradiance(sh, [0, 0, 1]))
    l98 = model.l98(altitude_m, sun_elevation_deg)
    print(f"L98 = {l98:.4f} W m^-2 sr^-1 (auto exposure 1/L98); zenith display code:",
          skysvd.display_code(zenith / l98))

    sky_map = model.sky_map(altitude_m, sun_elevation_deg)
    np.save(os.path.join(out, "sky_map.npy"), sky_map)
    frame = model.render(altitude_m, sun_elevation_deg, sun_azimuth_deg, yaw_deg=sun_azimuth_deg,
                         pitch_deg=90.0, fov_deg=180.0, projection="fisheye", width=256, height=256)
    write_ppm(os.path.join(out, "fisheye.ppm"), frame)
    print(f"wrote {out}/sky_map.npy {sky_map.shape} and {out}/fisheye.ppm {frame.shape[1]}x{frame.shape[0]}")


if __name__ == "__main__":
    main()
