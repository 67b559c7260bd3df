#!/usr/bin/env python3
"""Reference sky radiances from DISORT for the skysvd validation tests.

Reads the two atmospheres `rayleigh.toml` and `rayleigh_hg.toml` beside this file (they are in
skysvd's own TOML schema), solves each one as a plane-parallel atmosphere from the ground to the
top of the atmosphere with DISORT (the C port cdisort 2.1.3, through the `pydisort` package),
and writes

    crates/skysvd/tests/data/disort_reference.csv

Run it from anywhere:  python validation/disort/generate.py [--check] [--convergence]

  --check        also run the convention and sanity checks (thin-layer single scattering
                 against the closed form, aureole side, optical depth, zenith trend); cheap.
  --cross-check  also solve a coarser rayleigh_hg column with PythonicDISORT (an independent
                 pure-Python DISORT) and compare at the quadrature angles; needs PythonicDISORT.
  --convergence  also re-solve with twice the layers and twice the streams and report the
                 largest relative change over the whole grid (~40 min on 2 cores).

Conventions (see README.md): DISORT's azimuths are those of the *propagation* direction and
DISORT's phi0 is the azimuth of the beam's propagation. Our view azimuth is that of the
*viewing* direction relative to the *sun's* azimuth. Both are the opposite of a propagation
azimuth, so the two half-turns cancel: view_azimuth_deg = phi - phi0. We use phi0 = 0 and
pass phi = view_azimuth_deg. Looking up at elevation e means receiving light that propagates
downward, umu = -sin(e). DISORT's UU is the diffuse radiance (the direct beam is not in it).
"""

from __future__ import annotations

import argparse
import csv
import math
import multiprocessing
import os
import sys
import time
import tomllib
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import torch

import pydisort
from pydisort import Disort, DisortOptions

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
OUT_CSV = REPO / "crates" / "skysvd" / "tests" / "data" / "disort_reference.csv"

HEADER = [
    "case",
    "wavelength_nm",
    "altitude_m",
    "sun_elevation_deg",
    "view_azimuth_deg",
    "view_elevation_deg",
    "radiance_per_unit_irradiance",
]

# The output grid.
ALTITUDES_M = [0.0, 2000.0, 6000.0, 12000.0]
SUN_ELEVATIONS_DEG = [10.0, 30.0, 60.0]
VIEW_ELEVATIONS_DEG = [10.0, 30.0, 60.0, 90.0]
VIEW_AZIMUTHS_DEG = [0.0, 45.0, 90.0, 135.0, 180.0]

# Numerical settings: streams per case, layers, phase-function moments.
# 60 rather than 64 streams: with 64, a double-Gauss node lies within 7.6e-5 (relative) of
# sin(60 deg); cdisort then nudges umu0 by 1e-4 and the beam's particular solution is nearly
# singular, which corrupts radiances seen near the sun's zenith angle by up to ~100 %.
# check_streams() refuses any stream count with a node within MIN_NODE_GAP of a sun's umu0.
CASES = {
    "rayleigh": {"toml": "rayleigh.toml", "nstr": 60},
    "rayleigh_hg": {"toml": "rayleigh_hg.toml", "nstr": 60},
}
MIN_NODE_GAP = 1e-3
N_LAYERS = 160  # before the output altitudes are added as extra boundaries
# Legendre moments passed to DISORT. HG moments are g^l; 0.7^256 ~ 1e-40, so the
# Nakajima-Tanaka single-scattering correction sees the exact phase function.
N_MOMENTS = 256
# The layer grid is uniform in s in [0, 1] with z = top * (exp(a s) - 1) / (exp(a) - 1):
# ~14 m layers at the ground, ~2 km at 60 km.
GRID_STRETCH = 5.0
# Single-scattering albedos are capped at 1 - SSA_GAP, a precaution for the (nearly) conservative
# molecular layers, where 1 - ssa is 0 or 1e-16..1e-13 (cdisort itself only dithers ssa == 1).
# It changes the radiances by < 3e-7 (relative).
SSA_GAP = 1e-9


# --------------------------------------------------------------------------------------------
# The atmosphere, read from our TOML schema (the subset the validation cases use).
# --------------------------------------------------------------------------------------------


def spectral(value, wavelength_nm: float) -> float:
    """A SpectralValue of our schema at one wavelength."""
    if isinstance(value, (int, float)):
        return float(value)
    if "coefficient" in value:
        return value["coefficient"] * (wavelength_nm / 1000.0) ** (-value["exponent"])
    if "wavelengths_nm" in value:
        return float(np.interp(wavelength_nm, value["wavelengths_nm"], value["values"]))
    raise ValueError(f"unsupported spectral value {value!r}")


def phase_moments(phase: dict, nmom: int) -> np.ndarray:
    """DISORT Legendre moments chi_1..chi_nmom (chi_0 = 1 implied) of a phase function
    normalised to 1 over 4 pi: P(mu) = sum (2l+1) chi_l P_l(mu)."""
    chi = np.zeros(nmom)
    kind = phase["type"]
    if kind == "rayleigh":
        # 3/(16 pi) (1 + cos^2), no depolarisation: chi = 1, 0, 1/10, 0, ...
        chi[1] = 0.1
    elif kind == "henyey-greenstein":
        g = float(phase["g"])
        chi[:] = g ** np.arange(1, nmom + 1)
    else:
        raise ValueError(f"phase {kind!r} is not supported by this generator")
    return chi


def phase_value(phase: dict, cos_theta):
    """The phase function itself (per steradian x 4 pi, i.e. normalised to 1 over 4 pi)."""
    if phase["type"] == "rayleigh":
        return 0.75 * (1.0 + cos_theta**2)
    g = float(phase["g"])
    return (1.0 - g * g) / (1.0 + g * g - 2.0 * g * cos_theta) ** 1.5


def load_atmosphere(path: Path) -> dict:
    with open(path, "rb") as f:
        atm = tomllib.load(f)
    for c in atm["constituents"]:
        if c["density"]["type"] != "exponential":
            raise ValueError(f"{path}: only exponential densities are supported here")
    return atm


def layer_boundaries(top_m: float, n_layers: int) -> np.ndarray:
    """Layer boundaries in metres, descending from the top to 0, finer near the ground, with
    every output altitude a boundary."""
    s = np.linspace(0.0, 1.0, n_layers + 1)
    z = top_m * np.expm1(GRID_STRETCH * s) / math.expm1(GRID_STRETCH)
    z = np.union1d(z, ALTITUDES_M)
    # drop boundaries within 1 m of an output altitude (keeping the altitude itself)
    keep = [zz for zz in z if zz in ALTITUDES_M or min(abs(zz - a) for a in ALTITUDES_M) > 1.0]
    z = np.array(sorted(set(keep)))
    z[0], z[-1] = 0.0, top_m
    return z[::-1].copy()


def layer_optics(atm: dict, wavelength_nm: float, z_desc: np.ndarray, nmom: int):
    """Per layer (top first): optical depth, single-scattering albedo, moments chi_1..chi_nmom.
    Each constituent's optical depth is the exact integral of its exponential profile; the
    moments are mixed weighted by scattering optical depth."""
    z_hi, z_lo = z_desc[:-1], z_desc[1:]
    nl = len(z_lo)
    tau_ext = np.zeros(nl)
    tau_sca = np.zeros(nl)
    mom = np.zeros((nl, nmom))
    for c in atm["constituents"]:
        h = float(c["density"]["scale_height_m"])
        column = h * (np.exp(-z_lo / h) - np.exp(-z_hi / h))  # integral of the density, m
        ts = spectral(c["scattering_per_m"], wavelength_nm) * column
        ta = spectral(c.get("absorption_per_m", 0.0), wavelength_nm) * column
        tau_ext += ts + ta
        tau_sca += ts
        mom += ts[:, None] * phase_moments(c["phase"], nmom)[None, :]
    ssa = tau_sca / tau_ext
    mom /= tau_sca[:, None]
    return tau_ext, ssa, mom


def optical_depth(atm: dict, wavelength_nm: float, name: str | None = None, bottom_m=0.0) -> float:
    """Vertical optical depth from bottom_m to the top (scattering + absorption)."""
    top = atm["top_radius_m"] - atm["bottom_radius_m"]
    total = 0.0
    for c in atm["constituents"]:
        if name is not None and c["name"] != name:
            continue
        h = float(c["density"]["scale_height_m"])
        beta = spectral(c["scattering_per_m"], wavelength_nm) + spectral(
            c.get("absorption_per_m", 0.0), wavelength_nm
        )
        total += beta * h * (math.exp(-bottom_m / h) - math.exp(-top / h))
    return total


# --------------------------------------------------------------------------------------------
# DISORT
# --------------------------------------------------------------------------------------------


def check_streams(nstr: int, sun_elev_deg) -> None:
    """Refuse stream counts whose double-Gauss nodes (Gauss-Legendre on [0, 1], nstr/2 of
    them, as cdisort uses) come within MIN_NODE_GAP (relative) of a sun's umu0."""
    x, _ = np.polynomial.legendre.leggauss(nstr // 2)
    nodes = 0.5 * (x + 1.0)
    for e in sun_elev_deg:
        mu0 = math.sin(math.radians(e))
        gap = float(np.min(np.abs(nodes - mu0)) / mu0)
        if gap < MIN_NODE_GAP:
            raise ValueError(
                f"{nstr} streams: a quadrature node is {gap:.1e} (relative) from umu0 = sin({e:g} deg); "
                "pick another stream count"
            )


def disort_radiance(
    tau, ssa, mom, utau, albedo, sun_elev_deg, view_elev_deg, view_az_deg, nstr, quiet=True
) -> np.ndarray:
    """Diffuse downward radiance for fbeam = 1 seen looking up at each view elevation/azimuth
    (relative to the sun's azimuth), at each user optical depth (from the top) and each sun
    elevation. Returns an array [sun, utau, view_elevation, view_azimuth]."""
    nl, nmom = mom.shape
    check_streams(nstr, sun_elev_deg)
    # DISORT wants increasing umu: downward-travelling light has umu < 0.
    order = np.argsort(-np.sin(np.radians(view_elev_deg)), kind="stable")
    umu = -np.sin(np.radians(np.asarray(view_elev_deg)[order]))
    phi = np.asarray(view_az_deg, dtype=float)  # phi - phi0 = view azimuth, phi0 = 0

    # 'lamber' is always on (albedo 0 is a black ground): without it cdisort asks for a BRDF.
    flags = "usrtau,usrang,lamber,intensity_correction,old_intensity_correction"
    if quiet:
        flags += ",quiet"
    op = DisortOptions().flags(flags).nwave(1).ncol(len(sun_elev_deg)).accur(0.0)
    op.ds().nlyr = nl
    op.ds().nstr = nstr
    op.ds().nmom = nmom
    op.ds().nphase = nstr  # unused by the original (moment-based) intensity correction
    op.user_tau(np.asarray(utau, dtype=float))
    op.user_mu(umu)
    op.user_phi(phi)
    solver = Disort(op)

    nsun = len(sun_elev_deg)
    prop = torch.zeros((1, nsun, nl, 2 + nmom), dtype=torch.float64)
    prop[..., 0] = torch.from_numpy(tau)
    prop[..., 1] = torch.from_numpy(np.minimum(ssa, 1.0 - SSA_GAP))
    prop[..., 2:] = torch.from_numpy(mom)
    f64 = lambda a: torch.tensor(a, dtype=torch.float64)  # noqa: E731
    bc = {
        "umu0": f64([math.sin(math.radians(e)) for e in sun_elev_deg]),
        "phi0": f64([0.0] * nsun),
        "fbeam": f64([[1.0] * nsun]),
        "albedo": f64([[albedo] * nsun]),
        "fluor": f64([[0.0] * nsun]),
        "fisot": f64([[0.0] * nsun]),
    }
    solver.forward(prop, **bc)
    rad = solver.gather_rad().numpy()[0]  # [sun, phi, utau, umu]
    if not np.all(np.isfinite(rad)):
        raise RuntimeError(f"DISORT returned non-finite radiances ({nl} layers, {nstr} streams)")
    out = np.empty((nsun, len(utau), len(view_elev_deg), len(phi)))
    out[:, :, order, :] = np.transpose(rad, (0, 2, 3, 1))
    return out


def _solve_wavelength(case: str, wl: float, n_layers: int, nstr: int, nmom: int) -> np.ndarray:
    """One case at one wavelength: array [sun, altitude (ascending), view_elev, view_az]."""
    torch.set_num_threads(1)
    atm = load_atmosphere(HERE / CASES[case]["toml"])
    top = atm["top_radius_m"] - atm["bottom_radius_m"]
    z = layer_boundaries(top, n_layers)
    tau, ssa, mom = layer_optics(atm, wl, z, nmom)
    # user optical depths at the output altitudes (exact layer boundaries), increasing. The
    # same sequential sum as DISORT's own TAUC, so the ground is exactly the column total.
    cum = np.concatenate([[0.0], np.cumsum(tau)])
    alt_desc = sorted(ALTITUDES_M, reverse=True)
    utau = [cum[int(np.argmin(np.abs(z - a)))] for a in alt_desc]
    albedo = spectral(atm.get("ground_albedo", 0.0), wl)
    rad = disort_radiance(
        tau, ssa, mom, utau, albedo, SUN_ELEVATIONS_DEG, VIEW_ELEVATIONS_DEG, VIEW_AZIMUTHS_DEG, nstr
    )
    idx = [alt_desc.index(a) for a in ALTITUDES_M]
    return rad[:, idx]


def solve_cases(n_layers: int = N_LAYERS, nstr_factor: int = 1, nmom: int = N_MOMENTS, jobs: int = 0):
    """All radiances: {case: (n_layers_used, nstr, {wavelength: array [sun, alt, view_elev, view_az]})}.
    The (case, wavelength) solves run in parallel processes."""
    tasks = []
    for case, spec in CASES.items():
        atm = load_atmosphere(HERE / spec["toml"])
        for wl in atm["sampling"]["wavelengths_nm"]:
            tasks.append((case, float(wl), n_layers, spec["nstr"] * nstr_factor, nmom))
    jobs = jobs or os.cpu_count() or 1
    # Largest solves first so the pool stays busy.
    order = sorted(range(len(tasks)), key=lambda i: -tasks[i][3])
    if jobs > 1:
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as pool:
            futures = {i: pool.submit(_solve_wavelength, *tasks[i]) for i in order}
            arrays = {i: f.result() for i, f in futures.items()}
    else:
        arrays = {i: _solve_wavelength(*tasks[i]) for i in order}
    top = 60000.0
    out = {}
    for i, (case, wl, nl, nstr, _) in enumerate(tasks):
        atm = load_atmosphere(HERE / CASES[case]["toml"])
        top = atm["top_radius_m"] - atm["bottom_radius_m"]
        used = len(layer_boundaries(top, nl)) - 1
        out.setdefault(case, (used, nstr, {}))[2][wl] = arrays[i]
    return out


def rows(case: str, results: dict):
    for wl, rad in results.items():
        for ia, alt in enumerate(ALTITUDES_M):
            for isun, sun in enumerate(SUN_ELEVATIONS_DEG):
                for iv, ve in enumerate(VIEW_ELEVATIONS_DEG):
                    for iaz, az in enumerate(VIEW_AZIMUTHS_DEG):
                        if ve == 90.0 and az != 0.0:
                            continue
                        yield (case, wl, alt, sun, az, ve, rad[isun, ia, iv, iaz])


# --------------------------------------------------------------------------------------------
# Checks
# --------------------------------------------------------------------------------------------


def check_single_scattering() -> float:
    """One thin layer of the rayleigh_hg mixture: DISORT against the closed form
    I = F0 w P(cos T)/(4 pi) mu0/(mu0 - |mu|) (exp(-tau/mu0) - exp(-tau/|mu|)),
    cos T = sin(e_view) sin(e_sun) + cos(e_view) cos(e_sun) cos(view azimuth), i.e. the angle
    between the view direction and the direction to the sun. Proves the azimuth and umu sign
    conventions. Returns the largest relative error, and that under the opposite azimuth
    convention (view azimuth = 180 deg - DISORT phi), which must be large."""
    atm = load_atmosphere(HERE / CASES["rayleigh_hg"]["toml"])
    wl = 550.0
    tau_total = 1e-5
    comps = []
    for c in atm["constituents"]:
        comps.append((spectral(c["scattering_per_m"], wl), spectral(c["absorption_per_m"], wl), c["phase"]))
    bs = sum(b for b, _, _ in comps)
    be = bs + sum(a for _, a, _ in comps)
    ssa = bs / be
    mom = sum(b * phase_moments(p, N_MOMENTS) for b, _, p in comps) / bs
    suns = [10.0, 30.0, 60.0]
    views = [10.0, 20.0, 30.0, 60.0, 90.0]
    azs = [0.0, 30.0, 45.0, 90.0, 135.0, 180.0]
    rad = disort_radiance(
        np.array([tau_total]), np.array([ssa]), mom[None, :], [tau_total], 0.0, suns, views, azs, 32
    )[:, 0]
    worst = worst_flipped = 0.0
    for i, es in enumerate(suns):
        mu0 = math.sin(math.radians(es))
        for j, ev in enumerate(views):
            mu = math.sin(math.radians(ev))
            if abs(mu0 - mu) < 1e-9:
                geom = tau_total / mu0 * math.exp(-tau_total / mu0)
            else:
                geom = mu0 / (mu0 - mu) * (math.exp(-tau_total / mu0) - math.exp(-tau_total / mu))
            for k, az in enumerate(azs):
                for flip in (False, True):
                    a = math.radians(180.0 - az if flip else az)
                    ct = mu * mu0 + math.cos(math.radians(ev)) * math.cos(math.radians(es)) * math.cos(a)
                    p = sum(b * phase_value(ph, ct) for b, _, ph in comps) / bs
                    exact = ssa * p / (4 * math.pi) * geom
                    e = abs(rad[i, j, k] / exact - 1.0)
                    if flip:
                        worst_flipped = max(worst_flipped, e)
                    else:
                        worst = max(worst, e)
    return worst, worst_flipped


def run_checks(all_results: dict) -> bool:
    ok = True
    atm_r = load_atmosphere(HERE / "rayleigh.toml")
    atm_a = load_atmosphere(HERE / "rayleigh_hg.toml")
    # 1.24062e-6 * 0.55^-4 * 8000 = 0.10846 (infinite column); 0..60 km is 0.05 % less.
    t550_inf = 1.24062e-6 * 0.55**-4 * 8000.0
    t550 = optical_depth(atm_r, 550.0)
    print(f"Rayleigh optical depth at 550 nm: {t550:.5f} (0..60 km), {t550_inf:.5f} (infinite column)")
    ok &= abs(t550 - t550_inf * (1.0 - math.exp(-7.5))) < 1e-9 and abs(t550 - 0.1085) < 5e-4
    t_aer = optical_depth(atm_a, 550.0, "aerosol")
    ok &= abs(t_aer - 4.4e-5 * 1200.0 * (1.0 - math.exp(-50.0))) < 1e-9
    for wl in (440.0, 550.0, 680.0):
        print(
            f"  {wl:.0f} nm: molecules {optical_depth(atm_r, wl):.5f}, aerosol extinction "
            f"{optical_depth(atm_a, wl, 'aerosol'):.5f}"
        )

    err, err_flipped = check_single_scattering()
    print(
        f"thin-layer single scattering vs closed form: max relative error {err:.2e} "
        f"(opposite azimuth convention: {err_flipped:.2e})"
    )
    ok &= err < 1e-3 and err_flipped > 0.5

    # Aureole: looking toward the sun (azimuth 0) beats looking away (180) for a low sun.
    rad = all_results["rayleigh_hg"]
    isun = SUN_ELEVATIONS_DEG.index(10.0)
    for wl, r in rad.items():
        for ia, alt in enumerate(ALTITUDES_M):
            for iv, ve in enumerate(VIEW_ELEVATIONS_DEG[:-1]):
                a0, a180 = r[isun, ia, iv, 0], r[isun, ia, iv, -1]
                if not a0 > a180:
                    print(f"  FAIL aureole: {wl} nm {alt} m view {ve}: az0 {a0:.4e} <= az180 {a180:.4e}")
                    ok = False
    r = rad[550.0]
    print(
        "rayleigh_hg 550 nm, sea level, sun 10: az0/az180 at view 10,30,60 = "
        + ", ".join(f"{r[isun, 0, iv, 0] / r[isun, 0, iv, -1]:.2f}" for iv in range(3))
    )

    # Zenith radiance versus sun elevation.
    for case, res in all_results.items():
        for wl, r in res.items():
            z = r[:, 0, VIEW_ELEVATIONS_DEG.index(90.0), 0]
            print(f"  {case:11s} {wl:.0f} nm sea-level zenith, sun 10/30/60: " + " ".join(f"{v:.5e}" for v in z))
            if not (z[0] < z[1] < z[2]):
                print("  FAIL: zenith radiance should rise with the sun")
                ok = False
    return ok


def cross_check_pythonicdisort(case: str = "rayleigh_hg", n_layers: int = 60, nstr: int = 16):
    """The same column (coarser) solved by PythonicDISORT, an independent pure-Python
    implementation, compared at DISORT's quadrature angles (where PythonicDISORT needs no
    interpolation), with the NT correction and the case's Lambertian ground. Checks how the
    inputs are handed to cdisort (layer order, user optical depths, moments, albedo, fbeam)."""
    try:
        from PythonicDISORT import pydisort as pythonic
    except ImportError:
        print("PythonicDISORT is not installed: cross-check skipped")
        return None
    import warnings

    atm = load_atmosphere(HERE / CASES[case]["toml"])
    top = atm["top_radius_m"] - atm["bottom_radius_m"]
    z = layer_boundaries(top, n_layers)
    worst = 0.0
    for wl in atm["sampling"]["wavelengths_nm"]:
        tau, ssa, mom = layer_optics(atm, wl, z, N_MOMENTS)
        cum = np.concatenate([[0.0], np.cumsum(tau)])
        utau = [cum[int(np.argmin(np.abs(z - a)))] for a in sorted(ALTITUDES_M, reverse=True)]
        albedo = spectral(atm.get("ground_albedo", 0.0), wl)
        leg = np.concatenate([np.ones((len(tau), 1)), mom], axis=1)
        for sun in SUN_ELEVATIONS_DEG:
            mu0 = math.sin(math.radians(sun))
            kw = {"BDRF_Fourier_modes": [albedo]} if albedo > 0 else {}  # Lambertian: [albedo]
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                res = pythonic(
                    cum[1:], np.minimum(ssa, 1.0 - SSA_GAP), nstr, leg, mu0, 1.0, 0.0,
                    NLeg=nstr, f_arr=leg[:, nstr], NT_cor=True, **kw,
                )
            mu_down = res[0][nstr // 2 :]
            elev = list(np.degrees(np.arcsin(-mu_down)))
            ours = disort_radiance(tau, ssa, mom, utau, albedo, [sun], elev, VIEW_AZIMUTHS_DEG, nstr)[0]
            theirs = np.stack([res[-1](t, np.radians(VIEW_AZIMUTHS_DEG))[nstr // 2 :] for t in utau])
            worst = max(worst, float(np.max(np.abs(theirs / ours - 1.0))))
    print(
        f"cross-check against PythonicDISORT ({case}, {len(z) - 1} layers, {nstr} streams, "
        f"quadrature angles): max relative difference {worst:.2e}"
    )
    return worst


def convergence(base: dict, jobs: int) -> None:
    print("convergence: max (mean) |relative change| over the whole grid")
    for label, kw in (
        ("2x layers", {"n_layers": 2 * N_LAYERS}),
        ("2x streams", {"nstr_factor": 2}),
        ("2x both", {"n_layers": 2 * N_LAYERS, "nstr_factor": 2}),
    ):
        t0 = time.time()
        fine = solve_cases(jobs=jobs, **kw)
        for case in CASES:
            nl_b, ns_b, res_b = base[case]
            nl_f, ns_f, res_f = fine[case]
            rel = np.concatenate([(res_f[wl] / res_b[wl] - 1.0).ravel() for wl in res_b])
            print(
                f"  {case:11s} {label:10s} ({nl_b}->{nl_f} layers, {ns_b}->{ns_f} streams): "
                f"max {np.max(np.abs(rel)) * 100:.3f} %, mean {np.mean(np.abs(rel)) * 100:.4f} %"
            )
        print(f"  [{time.time() - t0:.0f} s]")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", action="store_true", help="run convention and sanity checks")
    ap.add_argument("--convergence", action="store_true", help="re-solve with 2x layers and streams")
    ap.add_argument("--cross-check", action="store_true", help="compare with PythonicDISORT (if installed)")
    ap.add_argument("--out", type=Path, default=OUT_CSV)
    ap.add_argument("--jobs", type=int, default=0, help="parallel processes (default: CPU count)")
    args = ap.parse_args()
    print(f"pydisort {pydisort.__version__} (cdisort 2.1.3), torch {torch.__version__}, numpy {np.__version__}")

    t0 = time.time()
    base = solve_cases(jobs=args.jobs)
    for case, (nl, ns, _) in base.items():
        print(f"{case}: {nl} layers, {ns} streams, {N_MOMENTS} moments")
    print(f"solved in {time.time() - t0:.1f} s")

    args.out.parent.mkdir(parents=True, exist_ok=True)
    n = 0
    with open(args.out, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(HEADER)
        for case in CASES:
            for case_, wl, alt, sun, az, ve, val in rows(case, base[case][2]):
                w.writerow([case_, f"{wl:g}", f"{alt:g}", f"{sun:g}", f"{az:g}", f"{ve:g}", f"{val:.6e}"])
                n += 1
    print(f"wrote {n} rows to {args.out}")

    ok = True
    if args.check:
        ok = run_checks({c: base[c][2] for c in CASES})
        print("checks:", "passed" if ok else "FAILED")
    if args.cross_check:
        worst = cross_check_pythonicdisort()
        if worst is not None and worst > 1e-3:
            print("cross-check FAILED")
            ok = False
    if args.convergence:
        convergence(base, args.jobs)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
