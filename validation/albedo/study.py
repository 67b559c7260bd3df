#!/usr/bin/env python3
"""How the sky's radiance depends on the ground albedo, and how well blends of a few baked
albedos follow it (docs/atmosphere.md, "Ground albedo between the baked values").

    python3 validation/albedo/study.py [path/to/skysvd]     (default target/release/skysvd)

Solves the `earth` reference (`skysvd query`, all orders) at albedos 0, 0.25, 0.5, 0.75 and 1
for 216 rows (altitudes 0 / 2 / 12 km, suns -4 / 2 / 10 / 40 deg, relative azimuths 0 / 60 /
180 deg, elevations -10 / -1 / 1 / 5 / 30 / 90 deg), at 440 / 550 / 680 nm and in linear sRGB,
then predicts the radiance at 0.25 and 0.75 from the others:

- the two-component form L(a) = L(0) + (L(1) - L(0)) (1 - S) a / (1 - a S), S the atmosphere's
  spherical albedo (the ground's light the air sends back down), with one S per channel (the
  median fitted over the rows) and with each row's own S (fitted from 0, 0.5 and 1);
- linear blends of the radiance over albedos 0 and 1, or 0, 0.5 and 1;
- blends in the model's gamma space, L^(1/2.4), as a model family blends its conditions today.

Prints |predicted / reference - 1| (median, 99th percentile, maximum) and the fitted S by sun.
Standard library only; two solves of about 30-60 s on a 2-core machine.
"""
import csv
import io
import subprocess
import sys

ALBEDOS = [0, 0.25, 0.5, 0.75, 1]
ROWS = [(h, sun, az, el) for h in [0, 2000, 12000] for sun in [-4, 2, 10, 40]
        for az in [0, 60, 180] for el in [-10, -1, 1, 5, 30, 90]]


def solve(binary, extra, columns):
    lines = ['altitude_m,sun_elevation_deg,view_azimuth_deg,view_elevation_deg,ground_albedo']
    lines += [f'{h},{sun},{az},{el},{a}' for a in ALBEDOS for (h, sun, az, el) in ROWS]
    out = subprocess.run([binary, 'query', '-q', *extra], input='\n'.join(lines) + '\n',
                         capture_output=True, text=True, check=True).stdout
    table = {}
    for r in csv.DictReader(io.StringIO(out)):
        key = tuple(r[k] for k in ['altitude_m', 'sun_elevation_deg', 'view_azimuth_deg', 'view_elevation_deg'])
        table.setdefault(key, {})[float(r['ground_albedo'])] = [float(r[c]) for c in columns]
    return table


def fitted_s(v, c):
    """S from L(0), L(0.5), L(1): (L1 - L0) / (L.5 - L0) = 2 (1 - S / 2) / (1 - S)."""
    r1, r5 = v[1][c] - v[0][c], v[0.5][c] - v[0][c]
    if not (r1 > 0 and r5 > 0 and r1 > 0.05 * v[1][c]) or r1 == r5:
        return None
    q = r1 / r5
    return (2 - q) / (1 - q)


def gamma_blend(x0, x1, w):
    g = lambda x: max(x, 0.0) ** (1 / 2.4)
    return ((1 - w) * g(x0) + w * g(x1)) ** 2.4


def study(table, names):
    for c, name in enumerate(names):
        fits = sorted(s for v in table.values() if (s := fitted_s(v, c)) is not None)
        s_one = fits[len(fits) // 2]
        errors = {}
        for v in table.values():
            l0, l5, l1 = v[0][c], v[0.5][c], v[1][c]
            s_row = fitted_s(v, c) or s_one
            for a in [0.25, 0.75]:
                want = v[a][c]
                if not want > 0:
                    continue
                half = (a / 0.5, 0, 0.5) if a < 0.5 else ((a - 0.5) / 0.5, 0.5, 1)
                rational = lambda s: l0 + (l1 - l0) * (1 - s) * a / (1 - a * s)
                predictions = {
                    'two components, one S per channel': rational(s_one),
                    "two components, each row's S": rational(s_row),
                    'radiance linear over 0, 1': l0 + a * (l1 - l0),
                    'radiance linear over 0, 0.5, 1': v[half[1]][c] + half[0] * (v[half[2]][c] - v[half[1]][c]),
                    'gamma space over 0, 1 (families today)': gamma_blend(l0, l1, a),
                    'gamma space over 0, 0.5, 1': gamma_blend(v[half[1]][c], v[half[2]][c], half[0]),
                }
                for k, p in predictions.items():
                    errors.setdefault(k, []).append(abs(p / want - 1))
        print(f'{name}: S median {s_one:.4f} (rows {fits[0]:.4f} .. {fits[-1]:.4f})')
        for k, e in errors.items():
            e.sort()
            print(f'  {k:42s} median {e[len(e) // 2]:.2e}  p99 {e[int(0.99 * len(e))]:.2e}  max {e[-1]:.2e}')


def main():
    binary = sys.argv[1] if len(sys.argv) > 1 else 'target/release/skysvd'
    spectral = solve(binary, ['--wavelengths', '440,550,680'], ['radiance_440', 'radiance_550', 'radiance_680'])
    study(spectral, ['440 nm', '550 nm', '680 nm'])
    for sun in ['-4', '2', '10', '40']:
        spread = [s for k, v in spectral.items() if k[1] == sun if (s := fitted_s(v, 0)) is not None]
        print(f'sun {sun:>3} deg, 440 nm: S {min(spread):.4f} .. {max(spread):.4f}')
    study(solve(binary, [], ['r', 'g', 'b']), ['linear sRGB r', 'linear sRGB g', 'linear sRGB b'])


if __name__ == '__main__':
    main()
