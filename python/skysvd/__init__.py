"""skysvd: a physically based clear sky (Rayleigh, Mie and ozone, all scattering orders),
tabulated over (altitude, sun elevation, sky-map direction) and compressed by truncated SVD,
I ≈ Σ_k s_k(h, φ_sun) t_k(θ, φ), for real-time display (after Yanagida et al.).

This package binds the Rust library: the runtime (:class:`Model`: sky maps, radiance, the sun,
lighting, the aerial perspective, display codes, CPU renders) and the offline solver
(:func:`bake`, :func:`compress`, :class:`Reference`). Every rule is the library's; this layer
broadcasts arguments, checks them and converts units.

Units and angles (docs/conventions.md):

- Angles are in **degrees** at this surface (the library works in radians inside).
- Altitudes in metres above the ground; radiance in W·m⁻²·sr⁻¹ per linear-sRGB channel
  (CIE 1931-weighted); irradiance in W·m⁻²; luminance cd/m² = 683 · Y with
  Y = 0.2126729 r + 0.7151522 g + 0.0721750 b.
- World frame x east, y north, z up. Azimuths are compass bearings, clockwise from north
  (north 0°, east 90°): direction = (cos e sin α, cos e cos α, sin e).
- A **view azimuth** is relative to the sun: view bearing − sun bearing (0° looks toward the
  sun; the sky is mirror-symmetric, so its sign does not matter). A **sun azimuth** is the
  sun's bearing.

Model queries outside the model's axes clamp to the nearest end, as at run time. NaN or
infinite inputs raise ``ValueError``; so do invalid values, unknown names and wrong shapes.
File problems raise ``OSError`` (``FileNotFoundError`` for a missing file); a malformed or
truncated file raises :class:`FormatError`, a subclass of ``OSError``.

Example::

    import skysvd
    model = skysvd.Model.load("earth.skysvd")
    rgb = model.radiance(1000.0, 20.0, view_azimuth_deg=[0, 90, 180], view_elevation_deg=10.0)
    frame = model.render(1000.0, 20.0, sun_azimuth_deg=135.0, yaw_deg=135.0, width=640, height=360)
    # A hillside 20 km away, 1° down: seen = surface · transmittance + inscatter.
    inscatter, transmittance = model.aerial_perspective(1000.0, 20.0, 60.0, -1.0, 20e3)
"""

from __future__ import annotations

import operator
import os
from typing import Any, Dict, List, NamedTuple, Optional, Sequence, Tuple, Union

import numpy as np

from . import _skysvd
from ._skysvd import (
    AERIAL_MODEL_BYTES,
    DEFAULT_AERIAL_GRID,
    EXPOSURE_PERCENTILE,
    LUMINOUS_EFFICACY_LM_PER_W,
    PAPER_MODEL_BYTES,
    PRESETS,
    SRGB_LUMINANCE_WEIGHTS,
    FormatError,
)

try:
    from importlib.metadata import PackageNotFoundError, version

    try:
        __version__ = version("skysvd")
    except PackageNotFoundError:  # pragma: no cover - running from a source tree
        __version__ = "0+unknown"
except ImportError:  # pragma: no cover
    __version__ = "0+unknown"

__all__ = [
    "Model",
    "AerialPerspective",
    "SurfaceLight",
    "Reference",
    "Table",
    "FormatError",
    "bake",
    "bake_family",
    "compress",
    "display_code",
    "exposure_from_ev100",
    "sh9_irradiance",
    "PRESETS",
    "PAPER_MODEL_BYTES",
    "AERIAL_MODEL_BYTES",
    "DEFAULT_AERIAL_GRID",
    "EXPOSURE_PERCENTILE",
    "LUMINOUS_EFFICACY_LM_PER_W",
    "SRGB_LUMINANCE_WEIGHTS",
]

ArrayLike = Union[float, int, Sequence[Any], np.ndarray]
PathLike = Union[str, "os.PathLike[str]"]


# --- argument handling -------------------------------------------------------------------


def _float_array(name: str, value: Any) -> np.ndarray:
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name}: expected numbers, got {type(value).__name__}: {e}") from None


def _refuse(name: str, a: np.ndarray, bad: np.ndarray, scalar_rule: str, array_rule: str) -> None:
    """Raises ``ValueError`` naming the first element of ``a`` where ``bad`` holds, if any."""
    if bad.any():
        if a.ndim == 0:
            raise ValueError(f"{name} must be {scalar_rule}, got {a[()]}")
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ValueError(f"{name} must be {array_rule}: {name}[{', '.join(map(str, index))}] is {a[index]}")


def _check_finite(name: str, a: np.ndarray) -> None:
    _refuse(name, a, ~np.isfinite(a), "a finite number", "finite")


def _scalar(name: str, value: Any) -> float:
    a = _float_array(name, value)
    if a.ndim != 0:
        raise ValueError(f"{name} must be a single number, got an array of shape {a.shape}")
    _check_finite(name, a)
    return float(a)


def _finite(name: str, value: Any) -> np.ndarray:
    a = _float_array(name, value)
    _check_finite(name, a)
    return a


def _distances(name: str, value: Any) -> np.ndarray:
    """Segment lengths, m: numbers >= 0, +inf (the whole ray) included."""
    a = _float_array(name, value)
    bad = np.isnan(a) | (a < 0)
    _refuse(name, a, bad, "a distance >= 0 m (inf: the whole ray)", "distances >= 0 m (inf: the whole ray)")
    return a


def _broadcast(**named: Any) -> Tuple[Tuple[int, ...], List[np.ndarray]]:
    """Broadcasts the arguments (finite numbers) together: (shape, flat contiguous float64
    copies)."""
    return _broadcast_arrays({n: _finite(n, v) for n, v in named.items()})


def _broadcast_arrays(arrays: Dict[str, np.ndarray]) -> Tuple[Tuple[int, ...], List[np.ndarray]]:
    """As :func:`_broadcast`, for arrays already converted and checked."""
    try:
        shape = np.broadcast_shapes(*(a.shape for a in arrays.values()))
    except ValueError:
        shapes = ", ".join(f"{n} {a.shape}" for n, a in arrays.items())
        raise ValueError(f"arguments do not broadcast together: {shapes}") from None
    flats = [np.ascontiguousarray(np.broadcast_to(a, shape), dtype=np.float64).ravel() for a in arrays.values()]
    return shape, flats


def _normals(name: str, normal: Any) -> np.ndarray:
    n = _float_array(name, normal)
    if n.ndim == 0 or n.shape[-1] != 3:
        raise ValueError(f"{name} must have shape (..., 3) (x east, y north, z up), got {n.shape}")
    _check_finite(name, n)
    length = np.sqrt((n * n).sum(axis=-1))
    if (length == 0).any():
        index = tuple(int(i) for i in np.argwhere(length == 0)[0])
        where = f" at {index}" if index else ""
        raise ValueError(f"{name} has zero length{where}: a normal needs a direction")
    return n


def _broadcast_with_normals(normal: Any, **named: Any) -> Tuple[Tuple[int, ...], List[np.ndarray], np.ndarray]:
    """As :func:`_broadcast`, with world normals (..., 3) whose leading axes broadcast with the
    other arguments: (shape, flat arguments, flat (3n,) normals)."""
    n = _normals("normal", normal)
    shape, flats = _broadcast(**named, normal_without_last_axis=n[..., 0])
    flat_n = np.ascontiguousarray(np.broadcast_to(n, shape + (3,)), dtype=np.float64).ravel()
    return shape, flats[:-1], flat_n


def _segments(
    altitude_m: Any, sun_elevation_deg: Any, view_azimuth_deg: Any, view_elevation_deg: Any, distance_m: Any
) -> Tuple[Tuple[int, ...], List[np.ndarray]]:
    """The arguments of a view-segment query broadcast together: finite numbers, and distances
    >= 0 m with +inf for the whole ray."""
    return _broadcast_arrays(
        {
            "altitude_m": _finite("altitude_m", altitude_m),
            "sun_elevation_deg": _finite("sun_elevation_deg", sun_elevation_deg),
            "view_azimuth_deg": _finite("view_azimuth_deg", view_azimuth_deg),
            "view_elevation_deg": _finite("view_elevation_deg", view_elevation_deg),
            "distance_m": _distances("distance_m", distance_m),
        }
    )


def _count(name: str, value: Any) -> int:
    v = operator.index(value)
    if v < 0:
        raise ValueError(f"{name} must be a count, got {v}")
    return v


def _orders(orders: Optional[int]) -> Optional[int]:
    if orders is None:
        return None
    # Beyond u32 the library's own "at most 200" check still names the limit.
    return min(_count("orders", orders), 2**32 - 1)


def _conditions(
    visibility_km: Optional[float], ozone_du: Optional[float], ground_albedo: Optional[float]
) -> Tuple[Optional[float], Optional[float], Optional[float]]:
    """The three conditions as finite numbers or None (their ranges are checked natively)."""
    named = (("visibility_km", visibility_km), ("ozone_du", ozone_du), ("ground_albedo", ground_albedo))
    v, o, a = (None if x is None else _scalar(n, x) for n, x in named)
    return (v, o, a)


def _wavelengths(wavelengths_nm: Optional[ArrayLike]) -> Optional[List[float]]:
    if wavelengths_nm is None:
        return None
    w = _float_array("wavelengths_nm", wavelengths_nm)
    if w.ndim > 1:
        raise ValueError(f"wavelengths_nm must be a list of wavelengths, got shape {w.shape}")
    w = w.ravel()
    if w.size == 0:
        raise ValueError("wavelengths_nm is empty")
    _check_finite("wavelengths_nm", w)
    return [float(x) for x in w]


def _shaped(flat: np.ndarray, shape: Tuple[int, ...], tail: Tuple[int, ...] = ()) -> np.ndarray:
    return flat.reshape(shape + tail)


def _scalar_or_array(values: np.ndarray, shape: Tuple[int, ...]) -> Any:
    out = values.reshape(shape)
    return out[()].item() if shape == () else out


# --- the runtime -------------------------------------------------------------------------


class AerialPerspective(NamedTuple):
    """The air between the eye and a surface at a distance: a surface of radiance ``L`` there
    is seen as ``L * transmittance + inscatter``."""

    #: Light the segment scatters toward the eye, linear sRGB W·m⁻²·sr⁻¹ (..., channels).
    inscatter: np.ndarray
    #: Transmittance of the segment per channel, 0…1 (..., channels).
    transmittance: np.ndarray


class SurfaceLight(NamedTuple):
    """The light reaching a surface point at its own altitude (:meth:`Model.surface_light`)."""

    #: Transmittance from the point to the sun per channel, 0…1 (..., 3).
    sun_transmittance: np.ndarray
    #: Solar irradiance on a surface facing the sun, W·m⁻² (..., 3); times max(0, n·s).
    sun_irradiance: np.ndarray
    #: Sky irradiance on the normal, W·m⁻² (..., 3), sun disc excluded (order-2 SH).
    sky_irradiance: np.ndarray



class Model:
    """A compressed sky model (``.skysvd``), the run-time side of skysvd.

    Load one with :meth:`load` or :meth:`from_bytes`. Every query takes the viewpoint altitude
    (m) and the sun elevation (degrees); values outside the model's axes clamp to the nearest
    end. Array arguments broadcast together (numpy rules); results add a trailing axis of 3
    linear-sRGB channels.
    """

    __slots__ = ("_m", "path")

    def __init__(self, native: "_skysvd.Model", path: Optional[str] = None) -> None:
        self._m = native
        self.path = path

    @classmethod
    def load(cls, path: PathLike) -> "Model":
        """Reads a ``.skysvd`` file. Raises ``FileNotFoundError``/``OSError`` for I/O problems
        and :class:`FormatError` for a malformed, truncated or foreign file."""
        p = os.fspath(path)
        return cls(_skysvd.Model.load(p), p)

    @classmethod
    def from_bytes(cls, data: Union[bytes, bytearray, memoryview], name: str = "<bytes>") -> "Model":
        """Decodes the bytes of a ``.skysvd`` file; ``name`` names it in error messages."""
        return cls(_skysvd.Model.from_bytes(bytes(data), name))

    # -- properties --

    @property
    def terms(self) -> int:
        """Number of SVD terms L, over all column groups."""
        return self._m.terms

    @property
    def column_groups(self) -> List[Tuple[int, int, int]]:
        """The column groups (bands of sky-map elevation rows, each its own SVD):
        (first row, rows, terms) per band; one band for a single-basis (version-1) model."""
        return list(self._m.column_groups)

    @property
    def precision(self) -> str:
        """Storage precision of the factors: ``'q8'``, ``'f16'`` or ``'f32'``."""
        return self._m.precision

    @property
    def transform(self) -> str:
        """What the SVD factors: ``'gamma'``, ``'log'`` or ``'linear'``."""
        return self._m.transform

    @property
    def atmosphere_name(self) -> str:
        """Name of the atmosphere the model was baked from."""
        return self._m.atmosphere_name

    @property
    def atmosphere_hash(self) -> str:
        """Hash of that atmosphere's description (16 hex digits)."""
        return self._m.atmosphere_hash

    @property
    def conditions(self) -> Dict[str, Optional[float]]:
        """The conditions the model shows: ``visibility_km``, ``ozone_du``, ``ground_albedo``
        (``None`` where its atmosphere does not define one); a family's selected ones."""
        v, o, a = self._m.conditions
        return {"visibility_km": v, "ozone_du": o, "ground_albedo": a}

    @property
    def condition_axes(self) -> Dict[str, List[float]]:
        """A model family's condition axes and their baked values (empty: one atmosphere)."""
        return {name: list(values) for name, values in self._m.condition_axes}

    def with_conditions(
        self,
        *,
        visibility_km: Optional[float] = None,
        ozone_du: Optional[float] = None,
        ground_albedo: Optional[float] = None,
    ) -> "Model":
        """This model at other conditions (a new model; this one is unchanged): a family
        interpolates between its baked conditions, each value clamped to its axis; ``None``
        keeps a value. A condition the model does not vary must be ``None`` or its own, else
        ``ValueError`` naming both."""
        v, o, a = _conditions(visibility_km, ozone_du, ground_albedo)
        return Model(self._m.with_conditions(v, o, a), self.path)

    @property
    def altitude_range_m(self) -> Tuple[float, float]:
        """(lowest, highest) viewpoint altitude of the axes, m."""
        return (self._m.altitude_min_m, self._m.altitude_max_m)

    @property
    def altitude_count(self) -> int:
        return self._m.altitude_count

    @property
    def sun_elevation_range_deg(self) -> Tuple[float, float]:
        """(lowest, highest) sun elevation of the axes, degrees."""
        return (self._m.sun_elevation_min_deg, self._m.sun_elevation_max_deg)

    @property
    def sun_elevation_count(self) -> int:
        return self._m.sun_elevation_count

    @property
    def altitudes_m(self) -> np.ndarray:
        """Altitudes of the model's grid, m (quadratic spacing, dense near the ground)."""
        return self._m.altitudes_m()

    @property
    def sun_elevations_deg(self) -> np.ndarray:
        """Sun elevations of the model's grid, degrees (uniform in asinh(φ/20°))."""
        return self._m.sun_elevations_deg()

    @property
    def sky_map_shape(self) -> Tuple[int, int, int]:
        """Shape of :meth:`sky_map`: (elevation rows, azimuth columns, 3)."""
        return (self._m.elevation_count, self._m.azimuth_count, 3)

    @property
    def bottom_radius_m(self) -> float:
        """Planet radius, m."""
        return self._m.bottom_radius_m

    @property
    def top_radius_m(self) -> float:
        """Radius of the top of the atmosphere, m."""
        return self._m.top_radius_m

    @property
    def sun_angular_radius_deg(self) -> float:
        """Apparent angular radius of the sun's disc, degrees."""
        return self._m.sun_angular_radius_deg

    @property
    def sun_limb_darkening_u(self) -> float:
        """Limb-darkening coefficient u: I(μ)/I(1) = 1 − u(1 − μ)."""
        return self._m.sun_limb_darkening_u

    @property
    def sun_solid_angle_sr(self) -> float:
        """π ρ² (1 − u/3), sr: sun irradiance / this = disc-centre radiance."""
        return self._m.sun_effective_solid_angle_sr

    @property
    def toa_irradiance_rgb(self) -> np.ndarray:
        """Solar irradiance at the top of the atmosphere per linear-sRGB channel, W·m⁻²."""
        return np.array(self._m.toa_irradiance_rgb, dtype=np.float64)

    @property
    def has_aerial(self) -> bool:
        """Whether the model carries an aerial perspective (:meth:`aerial_perspective`,
        :meth:`surface_light`)."""
        return self._m.aerial is not None

    @property
    def aerial_terms(self) -> Optional[int]:
        """SVD terms of the aerial perspective (None without one)."""
        a = self._m.aerial
        return None if a is None else a[0]

    @property
    def aerial_grid(self) -> Optional[Tuple[int, int, int]]:
        """(azimuths, elevations, distances) of the aerial perspective's grid, as
        :func:`bake`'s ``aerial_grid`` (None without one)."""
        a = self._m.aerial
        return None if a is None else (a[1], a[2], a[3])

    def __repr__(self) -> str:
        e, z, _ = self.sky_map_shape
        aerial = "" if self.aerial_grid is None else ", aerial %dx%dx%d" % self.aerial_grid
        return (
            f"<skysvd.Model {self.atmosphere_name!r}: {self.terms} terms {self.precision} {self.transform}, "
            f"{self.altitude_count} altitudes x {self.sun_elevation_count} suns x {z}x{e} sky map{aerial}>"
        )

    # -- sky maps and radiance --

    def sky_map(self, altitude_m: float, sun_elevation_deg: float) -> np.ndarray:
        """The reconstructed sky map for a viewpoint and sun: float32 array
        ``[elevation row][azimuth column][rgb]``, shape :attr:`sky_map_shape`, linear sRGB
        W·m⁻²·sr⁻¹. Row elevations and column (relative) azimuths: :meth:`sky_map_axes`.

        I(h, φ_sun, θ, φ) = row_scale · column_scale · f(Σ_k s_k t_k), s_k bilinear in the axes.
        """
        return self._m.sky_map(_scalar("altitude_m", altitude_m), _scalar("sun_elevation_deg", sun_elevation_deg))

    def sky_map_axes(self, altitude_m: float) -> Tuple[np.ndarray, np.ndarray]:
        """(row elevations, degrees; column azimuths relative to the sun, degrees in [0, 180])
        of :meth:`sky_map` at an altitude. The geometric horizon (below 0° seen from above
        the ground) lies between the two middle rows."""
        return self._m.sky_map_axes(_scalar("altitude_m", altitude_m))

    def radiance(
        self,
        altitude_m: ArrayLike,
        sun_elevation_deg: ArrayLike,
        view_azimuth_deg: ArrayLike,
        view_elevation_deg: ArrayLike,
    ) -> np.ndarray:
        """Sky radiance (sun disc excluded), linear sRGB W·m⁻²·sr⁻¹: float32 (..., 3).

        ``view_azimuth_deg`` is relative to the sun (view bearing − sun bearing). The four
        arguments broadcast together; each distinct (altitude, sun elevation) pair
        reconstructs its sky map once, then every direction is a bilinear lookup.
        """
        shape, (h, s, a, e) = _broadcast(
            altitude_m=altitude_m,
            sun_elevation_deg=sun_elevation_deg,
            view_azimuth_deg=view_azimuth_deg,
            view_elevation_deg=view_elevation_deg,
        )
        return _shaped(self._m.radiance(h, s, a, e), shape, (3,))

    # -- the sun --

    def _sun(self, what: str, altitude_m: ArrayLike, sun_elevation_deg: ArrayLike) -> np.ndarray:
        shape, (h, s) = _broadcast(altitude_m=altitude_m, sun_elevation_deg=sun_elevation_deg)
        return _shaped(self._m.sun(what, h, s), shape, (3,))

    def sun_radiance(self, altitude_m: ArrayLike, sun_elevation_deg: ArrayLike) -> np.ndarray:
        """Radiance at the centre of the sun's disc, W·m⁻²·sr⁻¹, float32 (..., 3):
        L₀ = E / (π ρ² (1 − u/3)); toward the limb multiply by 1 − u(1 − cos α')."""
        return self._sun("radiance", altitude_m, sun_elevation_deg)

    def sun_irradiance(self, altitude_m: ArrayLike, sun_elevation_deg: ArrayLike) -> np.ndarray:
        """Solar irradiance on a surface facing the sun, W·m⁻², float32 (..., 3):
        E = T(h, φ_sun) · E_toa."""
        return self._sun("irradiance", altitude_m, sun_elevation_deg)

    def sun_transmittance(self, altitude_m: ArrayLike, sun_elevation_deg: ArrayLike) -> np.ndarray:
        """Transmittance from the viewpoint to the sun per channel, float32 (..., 3)."""
        return self._sun("transmittance", altitude_m, sun_elevation_deg)

    # -- lighting --

    def irradiance(
        self,
        altitude_m: ArrayLike,
        sun_elevation_deg: ArrayLike,
        sun_azimuth_deg: ArrayLike,
        normal: ArrayLike,
    ) -> np.ndarray:
        """Sky irradiance (sun disc excluded) on surfaces of world normal ``normal`` (..., 3)
        (x east, y north, z up; any non-zero length), W·m⁻², float32 (..., 3):
        E(n) = ∫ L(ω) max(0, n·ω) dω over the whole sphere. The sun's own light is
        :meth:`sun_irradiance` · max(0, n·s). ``sun_azimuth_deg`` is the sun's bearing;
        altitude, sun elevation, sun azimuth and ``normal[..., 0]`` broadcast together."""
        shape, (h, s, a), flat_n = _broadcast_with_normals(
            normal, altitude_m=altitude_m, sun_elevation_deg=sun_elevation_deg, sun_azimuth_deg=sun_azimuth_deg
        )
        return _shaped(self._m.irradiance(h, s, a, flat_n), shape, (3,))

    def sh9(self, altitude_m: ArrayLike, sun_elevation_deg: ArrayLike, sun_azimuth_deg: ArrayLike) -> np.ndarray:
        """Order-2 spherical-harmonic coefficients of the sky's radiance (sun disc excluded),
        L_lm = ∫ L(ω) Y_lm(ω) dω in the world frame, basis order Y00, Y1-1, Y10, Y11, Y2-2,
        Y2-1, Y20, Y21, Y22 (Sloan): float32 (..., 9, 3). :func:`sh9_irradiance` turns them
        into irradiance for any normal."""
        shape, (h, s, a) = _broadcast(
            altitude_m=altitude_m, sun_elevation_deg=sun_elevation_deg, sun_azimuth_deg=sun_azimuth_deg
        )
        return _shaped(self._m.sh9(h, s, a), shape, (9, 3))

    # -- the aerial perspective --

    def aerial_perspective(
        self,
        altitude_m: ArrayLike,
        sun_elevation_deg: ArrayLike,
        view_azimuth_deg: ArrayLike,
        view_elevation_deg: ArrayLike,
        distance_m: ArrayLike,
    ) -> AerialPerspective:
        """The air between the eye and a surface ``distance_m`` metres along a view ray:
        ``(inscatter, transmittance)``, float32 (..., 3) each, so that a surface of radiance L
        there is seen as ``L * transmittance + inscatter`` (W·m⁻²·sr⁻¹, linear sRGB).

        ``view_azimuth_deg`` is relative to the sun, as for :meth:`radiance`. Distances are
        ≥ 0; one of at least the view ray's length (to the ground or the top of the
        atmosphere; ``inf``) gives the sky's :meth:`radiance` and the whole ray's transmittance,
        0 the eye (no in-scatter, transmittance 1). The five arguments broadcast together; each
        distinct (altitude, sun elevation) pair reconstructs its sky map and aerial volume once.
        ``ValueError`` if the model has no aerial perspective (:attr:`has_aerial`).
        """
        shape, (h, s, a, e, d) = _segments(
            altitude_m, sun_elevation_deg, view_azimuth_deg, view_elevation_deg, distance_m
        )
        inscatter, transmittance = self._m.aerial_perspective(h, s, a, e, d)
        return AerialPerspective(_shaped(inscatter, shape, (3,)), _shaped(transmittance, shape, (3,)))

    def surface_light(
        self,
        altitude_m: ArrayLike,
        sun_elevation_deg: ArrayLike,
        sun_azimuth_deg: ArrayLike,
        normal: ArrayLike,
    ) -> SurfaceLight:
        """The light on a surface point at its own altitude ``altitude_m`` (a terrain point,
        not the viewpoint), the sun ``sun_elevation_deg`` above that point's horizon at bearing
        ``sun_azimuth_deg``, for world normals ``normal`` (..., 3) (any non-zero length):
        ``(sun_transmittance, sun_irradiance, sky_irradiance)``, float32 (..., 3) each.
        A Lambertian surface of albedo ρ has radiance ρ/π · (sun_irradiance · max(0, n·s) +
        sky_irradiance). The sky's part comes from the model's order-2 SH at that altitude (no
        sky map is reconstructed). Broadcasting as :meth:`irradiance`; ``ValueError`` if the
        model has no aerial perspective."""
        shape, (h, s, a), flat_n = _broadcast_with_normals(
            normal, altitude_m=altitude_m, sun_elevation_deg=sun_elevation_deg, sun_azimuth_deg=sun_azimuth_deg
        )
        parts = self._m.surface_light(h, s, a, flat_n)
        return SurfaceLight(*(_shaped(p, shape, (3,)) for p in parts))

    # -- display --

    def l98(self, altitude_m: ArrayLike, sun_elevation_deg: ArrayLike) -> Union[float, np.ndarray]:
        """The auto-exposure key: the solid-angle-weighted 98th percentile of luminance weight
        Y (W·m⁻²·sr⁻¹) over the sky-map texels above the geometric horizon. Auto exposure is
        1 / L98. A float for scalar arguments, else a float64 array."""
        shape, (h, s) = _broadcast(altitude_m=altitude_m, sun_elevation_deg=sun_elevation_deg)
        return _scalar_or_array(self._m.l98(h, s), shape)

    def _view_args(
        self,
        altitude_m: float,
        sun_elevation_deg: float,
        sun_azimuth_deg: float,
        yaw_deg: float,
        pitch_deg: float,
        fov_deg: float,
        projection: str,
        width: int,
        height: int,
    ) -> Tuple[float, float, float, float, float, float, str, int, int]:
        if not isinstance(projection, str):
            raise ValueError(f"projection must be a string, got {type(projection).__name__}")
        return (
            _scalar("altitude_m", altitude_m),
            _scalar("sun_elevation_deg", sun_elevation_deg),
            _scalar("sun_azimuth_deg", sun_azimuth_deg),
            _scalar("yaw_deg", yaw_deg),
            _scalar("pitch_deg", pitch_deg),
            _scalar("fov_deg", fov_deg),
            projection,
            operator.index(width),
            operator.index(height),
        )

    def render(
        self,
        altitude_m: float,
        sun_elevation_deg: float,
        sun_azimuth_deg: float = 0.0,
        *,
        yaw_deg: float = 0.0,
        pitch_deg: float = 10.0,
        fov_deg: float = 70.0,
        projection: str = "perspective",
        width: int = 1280,
        height: int = 720,
        exposure: Union[str, float] = "auto",
        sun_disc: bool = True,
    ) -> np.ndarray:
        """A display frame through the runtime's CPU renderer: uint8 (height, width, 3) sRGB,
        code = round(255 · sRGB(1 − e^(−exposure · radiance))).

        ``yaw_deg`` is the bearing of the view centre, ``pitch_deg`` its elevation; image right
        is yaw + 90°. ``projection``: ``'perspective'`` (``fov_deg`` horizontal),
        ``'fisheye'`` (equidistant, ``fov_deg`` across the shorter side; black outside the
        circle) or ``'equirect'`` (the whole sphere). ``exposure``: ``'auto'`` (1 / L98) or an
        EV100 number (exposure = 683 / (1.2 · 2^EV100)). ``sun_disc`` draws the sun's disc.
        """
        if isinstance(exposure, str):
            if exposure != "auto":
                raise ValueError(f"exposure '{exposure}': expected 'auto' or an EV100 number")
            ev100: Optional[float] = None
        else:
            if isinstance(exposure, bool):
                raise ValueError("exposure must be 'auto' or an EV100 number, got a bool")
            ev100 = _scalar("exposure", exposure)
        args = self._view_args(
            altitude_m, sun_elevation_deg, sun_azimuth_deg, yaw_deg, pitch_deg, fov_deg, projection, width, height
        )
        return self._m.render(*args, ev100, bool(sun_disc))

    def render_linear(
        self,
        altitude_m: float,
        sun_elevation_deg: float,
        sun_azimuth_deg: float = 0.0,
        *,
        yaw_deg: float = 0.0,
        pitch_deg: float = 10.0,
        fov_deg: float = 70.0,
        projection: str = "perspective",
        width: int = 1280,
        height: int = 720,
        sun_disc: bool = True,
    ) -> np.ndarray:
        """A linear frame (radiance, W·m⁻²·sr⁻¹, sun disc included unless ``sun_disc`` is
        false): float32 (height, width, 3). Camera arguments as in :meth:`render`."""
        args = self._view_args(
            altitude_m, sun_elevation_deg, sun_azimuth_deg, yaw_deg, pitch_deg, fov_deg, projection, width, height
        )
        return self._m.render_linear(*args, bool(sun_disc))


def sh9_irradiance(sh: ArrayLike, normal: ArrayLike) -> np.ndarray:
    """Irradiance (W·m⁻²) from order-2 SH coefficients ``sh`` (9, 3) (as :meth:`Model.sh9`
    returns) on surfaces of normal ``normal`` (..., 3), any non-zero length:
    E(n) = Σ Â_l L_lm Y_lm(n), Â₀ = π, Â₁ = 2π/3, Â₂ = π/4 (Ramamoorthi & Hanrahan 2001),
    clamped at 0. float32 (..., 3)."""
    c = _float_array("sh", sh)
    if c.shape != (9, 3):
        raise ValueError(f"sh must have shape (9, 3), got {c.shape}")
    _check_finite("sh", c)
    n = _normals("normal", normal)
    unit = n / np.sqrt((n * n).sum(axis=-1, keepdims=True))
    flat = np.ascontiguousarray(unit, dtype=np.float64).ravel()
    return _shaped(_skysvd.sh9_irradiance(np.ascontiguousarray(c).ravel(), flat), n.shape[:-1], (3,))


def display_code(x: ArrayLike) -> Union[int, np.ndarray]:
    """8-bit display codes of exposed linear values x = exposure · radiance:
    round(255 · sRGB(1 − e^(−x))), 0 for NaN or x ≤ 0. uint8 array of x's shape (an int for
    a scalar)."""
    a = _float_array("x", x)
    return _scalar_or_array(_skysvd.display_code(np.ascontiguousarray(a).ravel()), a.shape)


def exposure_from_ev100(ev100: ArrayLike) -> Union[float, np.ndarray]:
    """The linear exposure of a photographic EV100 for radiance in W·m⁻²·sr⁻¹:
    683 / (1.2 · 2^EV100) (saturation-based, ISO 2720). A float for a scalar."""
    a = _float_array("ev100", ev100)
    _check_finite("ev100", a)
    return _scalar_or_array(_skysvd.exposure_from_ev100(np.ascontiguousarray(a).ravel()), a.shape)


# --- the solver --------------------------------------------------------------------------


class Reference:
    """The physical reference sky of an atmosphere, the path ``skysvd query`` computes:
    the atmosphere is solved once here (transmittance and all scattering orders; seconds),
    then every query integrates along its view ray.

    ``atmosphere``: a preset (:data:`PRESETS`) or the path of an atmosphere TOML file.
    ``orders``: highest scattering order (``None``: the atmosphere's setting; 0 = until
    converged). ``visibility_km``, ``ozone_du``, ``ground_albedo``: conditions applied to the
    atmosphere before it is solved (docs/atmosphere.md "Conditions"; ``None``: its own).
    """

    __slots__ = ("_r",)

    def __init__(
        self,
        atmosphere: Union[str, "os.PathLike[str]"] = "earth",
        orders: Optional[int] = None,
        *,
        visibility_km: Optional[float] = None,
        ozone_du: Optional[float] = None,
        ground_albedo: Optional[float] = None,
    ) -> None:
        self._r = _skysvd.Reference(
            os.fspath(atmosphere), _orders(orders), _conditions(visibility_km, ozone_du, ground_albedo)
        )

    @property
    def atmosphere_name(self) -> str:
        return self._r.atmosphere_name

    @property
    def top_altitude_m(self) -> float:
        """Height of the top of the atmosphere above the ground, m."""
        return self._r.top_altitude_m

    @property
    def wavelengths_nm(self) -> np.ndarray:
        """Wavelengths of the solution, nm."""
        return np.array(self._r.wavelengths_nm, dtype=np.float64)

    @property
    def scattering_orders(self) -> int:
        """Scattering orders the solve summed."""
        return self._r.scattering_orders

    def __repr__(self) -> str:
        return f"<skysvd.Reference {self.atmosphere_name!r}: {self.scattering_orders} orders>"

    def radiance(
        self,
        altitude_m: ArrayLike,
        sun_elevation_deg: ArrayLike,
        view_azimuth_deg: ArrayLike,
        view_elevation_deg: ArrayLike,
        wavelengths_nm: Optional[ArrayLike] = None,
    ) -> np.ndarray:
        """Sky radiance (direct sun excluded) as ``skysvd query`` computes it: float64
        (..., 3) linear sRGB W·m⁻²·sr⁻¹, or with ``wavelengths_nm`` (k values, 360–830 nm)
        spectral radiance W·m⁻²·sr⁻¹·nm⁻¹ (..., k) from a solve at exactly those
        wavelengths (solved on first use, then kept).

        The arguments broadcast together; ``view_azimuth_deg`` is relative to the sun.
        Altitudes must lie in 0..top of the atmosphere, sun elevations in −20°..90°, view
        elevations in −90°..90° (``ValueError`` otherwise). Queries run in parallel with the
        GIL released.
        """
        w = _wavelengths(wavelengths_nm)
        shape, (h, s, a, e) = _broadcast(
            altitude_m=altitude_m,
            sun_elevation_deg=sun_elevation_deg,
            view_azimuth_deg=view_azimuth_deg,
            view_elevation_deg=view_elevation_deg,
        )
        return _shaped(self._r.radiance(h, s, a, e, w), shape, (3 if w is None else len(w),))

    def sun_radiance(
        self, altitude_m: ArrayLike, sun_elevation_deg: ArrayLike, wavelengths_nm: Optional[ArrayLike] = None
    ) -> np.ndarray:
        """Radiance at the centre of the sun's disc, T_sun · E_sun / (π ρ² (1 − u/3)):
        float64 (..., 3) linear sRGB, or (..., k) spectral at ``wavelengths_nm``. Zero when
        the planet hides the sun."""
        w = _wavelengths(wavelengths_nm)
        shape, (h, s) = _broadcast(altitude_m=altitude_m, sun_elevation_deg=sun_elevation_deg)
        return _shaped(self._r.sun_radiance(h, s, w), shape, (3 if w is None else len(w),))

    def aerial_perspective(
        self,
        altitude_m: ArrayLike,
        sun_elevation_deg: ArrayLike,
        view_azimuth_deg: ArrayLike,
        view_elevation_deg: ArrayLike,
        distance_m: ArrayLike,
        wavelengths_nm: Optional[ArrayLike] = None,
    ) -> AerialPerspective:
        """The physical aerial perspective of view segments, as ``skysvd query`` with a
        ``distance_m`` column computes it: ``(inscatter, transmittance)``, float64 (..., 3)
        linear sRGB (the transmittance per channel is the transmitted fraction of the solar
        spectrum as that channel sees it), or with ``wavelengths_nm`` spectral (..., k) each.

        The segment is the first ``distance_m`` metres (≥ 0; ``inf`` or more than the ray's
        length: the whole ray, whose in-scatter is :meth:`radiance`) of the view ray; the
        ground's reflection counts only if the segment reaches the ground. Arguments broadcast
        and are checked as for :meth:`radiance`.
        """
        w = _wavelengths(wavelengths_nm)
        shape, (h, s, a, e, d) = _segments(
            altitude_m, sun_elevation_deg, view_azimuth_deg, view_elevation_deg, distance_m
        )
        inscatter, transmittance = self._r.aerial_perspective(h, s, a, e, d, w)
        tail = (3 if w is None else len(w),)
        return AerialPerspective(_shaped(inscatter, shape, tail), _shaped(transmittance, shape, tail))


class Table:
    """A baked sky table (``.skytable``): the uncompressed I(h, φ_sun, θ, φ), read whole."""

    __slots__ = ("_t", "path")

    def __init__(self, native: "_skysvd.Table", path: Optional[str] = None) -> None:
        self._t = native
        self.path = path

    @classmethod
    def load(cls, path: PathLike) -> "Table":
        """Reads a ``.skytable`` file (``OSError``/:class:`FormatError` as :meth:`Model.load`)."""
        p = os.fspath(path)
        return cls(_skysvd.Table.load(p), p)

    @property
    def atmosphere_name(self) -> str:
        return self._t.atmosphere_name

    @property
    def atmosphere_toml(self) -> str:
        """The atmosphere the table was baked from, as canonical TOML."""
        return self._t.atmosphere_toml

    @property
    def channels(self) -> List[str]:
        """Channel names: ``['r', 'g', 'b']``, ``['x', 'y', 'z']`` or ``['luminance']``."""
        return self._t.channels

    @property
    def toa_irradiance(self) -> np.ndarray:
        """Solar irradiance at the top of the atmosphere per channel (W·m⁻², or lux)."""
        return np.array(self._t.toa_irradiance, dtype=np.float64)

    @property
    def altitudes_m(self) -> np.ndarray:
        return self._t.altitudes_m()

    @property
    def sun_elevations_deg(self) -> np.ndarray:
        return self._t.sun_elevations_deg()

    @property
    def radiance(self) -> np.ndarray:
        """float32 ``[altitude][sun][elevation row][azimuth column][channel]`` (a new copy
        on each access)."""
        return self._t.radiance()

    @property
    def sun_transmittance(self) -> np.ndarray:
        """float32 ``[altitude][sun][channel]``."""
        return self._t.sun_transmittance()


def bake(
    output_path: PathLike,
    atmosphere: Union[str, "os.PathLike[str]"] = "earth",
    *,
    orders: Optional[int] = None,
    altitudes: int = 32,
    altitude_min_m: float = 0.0,
    altitude_max_m: float = 20000.0,
    sun_elevations: int = 128,
    sun_min_deg: float = -12.0,
    sun_max_deg: float = 90.0,
    sky_map: Tuple[int, int] = (64, 64),
    channels: str = "rgb",
    aerial_grid: Optional[Tuple[int, int, int]] = DEFAULT_AERIAL_GRID,
    visibility_km: Optional[float] = None,
    ozone_du: Optional[float] = None,
    ground_albedo: Optional[float] = None,
) -> Dict[str, Any]:
    """Tabulates the sky of an atmosphere into a ``.skytable`` file, as ``skysvd bake``
    (same options and defaults: the paper's 32 altitudes × 128 sun elevations × 64 × 64, and
    the aerial perspective on the ``DEFAULT_AERIAL_GRID``, 16 × 64 × 16).

    ``sky_map`` is (azimuths, elevations), as ``--sky-map AZIMUTHSxELEVATIONS``; elevations
    must be even, every count in 2..=4096. Sun elevations lie in −20°..90°. ``channels``:
    ``'rgb'`` (linear sRGB; what :func:`compress` takes), ``'xyz'`` or ``'luminance'``.
    ``aerial_grid`` is the aerial perspective's (azimuths, elevations, distances), as
    ``--aerial-grid``: counts in 2..=256, elevations even; ``None`` bakes none
    (``--no-aerial``); it is baked for ``'rgb'`` tables only. ``visibility_km``, ``ozone_du``,
    ``ground_albedo``: conditions applied to the atmosphere first (``bake --visibility-km``
    …; docs/atmosphere.md "Conditions"), e.g. to bake a model family's shards.
    Runs with the GIL released; returns a summary dict (path, bytes, atmosphere, channels,
    entries, radiance_min/max, aerial (azimuths, elevations, distances, fractions; or None),
    solve_s, tabulate_s, write_s).
    """
    try:
        azimuths, elevations = sky_map
    except (TypeError, ValueError):
        raise ValueError(f"sky_map must be (azimuths, elevations), got {sky_map!r}") from None
    if not isinstance(channels, str):
        raise ValueError(f"channels must be a string, got {type(channels).__name__}")
    grid = None
    if aerial_grid is not None:
        try:
            counts = tuple(aerial_grid)
        except TypeError:
            counts = ()
        if len(counts) != 3:
            raise ValueError(f"aerial_grid must be (azimuths, elevations, distances) or None, got {aerial_grid!r}")
        names = ("azimuths", "elevations", "distances")
        grid = tuple(_count(f"aerial_grid {n}", v) for n, v in zip(names, counts))
    return _skysvd.bake(
        os.fspath(output_path),
        os.fspath(atmosphere),
        _orders(orders),
        _conditions(visibility_km, ozone_du, ground_albedo),
        _count("altitudes", altitudes),
        _scalar("altitude_min_m", altitude_min_m),
        _scalar("altitude_max_m", altitude_max_m),
        _count("sun_elevations", sun_elevations),
        _scalar("sun_min_deg", sun_min_deg),
        _scalar("sun_max_deg", sun_max_deg),
        _count("sky_map azimuths", azimuths),
        _count("sky_map elevations", elevations),
        channels,
        grid,
    )


def compress(
    table_path: Union[PathLike, Sequence[PathLike]],
    output_path: PathLike,
    *,
    max_error_codes: float = 1.0,
    terms: Optional[int] = None,
    precision: str = "q8",
    max_bytes: Optional[int] = PAPER_MODEL_BYTES,
    transform: str = "gamma",
    row_weights: bool = True,
    offgrid_skies: int = 48,
    offgrid_directions: int = 128,
    aerial: bool = True,
    aerial_terms: Optional[int] = None,
    aerial_max_bytes: int = AERIAL_MODEL_BYTES,
    column_groups: str = "default",
    codec: str = "deflate",
) -> Dict[str, Any]:
    """Compresses an RGB ``.skytable`` into a ``.skysvd`` model, as ``skysvd compress``; a
    sequence of tables is a model family's shards (tables of one atmosphere baked under
    different conditions, every combination once; the first one's conditions are the default;
    the off-grid check runs there).

    ``max_error_codes``: target fixed-exposure error in 8-bit codes (the CLI's ``1/255`` is
    1.0); the smallest model meeting it (and the adaptive targets, 2 codes max and 0.5 at
    the 99.9th percentile) is chosen, else the best that fits ``max_bytes`` (``None`` or 0:
    no limit). ``column_groups``: the bands of sky-map rows factored separately,
    ``'default'``, ``'one'`` (a single basis) or ``'0-27,28-31,...'`` (as the CLI's
    ``--column-groups``). ``terms``: keep exactly this many in every group instead. ``precision``:
    ``'q8'``, ``'f16'`` or ``'f32'``; ``transform``: ``'gamma'``, ``'log'`` or ``'linear'``;
    ``row_weights``: the reweighted second SVD that evens out the worst errors across skies.
    ``offgrid_skies`` × ``offgrid_directions`` random off-grid samples are compared with the
    physical reference (0 skips that solve), and as many segments of the aerial perspective.
    ``aerial``: compress the table's aerial perspective into the model (``False``:
    ``--no-aerial``), with exactly ``aerial_terms`` terms or the most that fit
    ``aerial_max_bytes`` bytes of aerial data. ``codec``: how the file stores a q8 model's
    blocks, ``'deflate'`` (file version 4, about a third of the bytes: more terms in ``max_bytes``)
    or ``'none'`` (versions 1 to 3, for readers built before version 4).

    Returns the report: path, terms (over all groups), precision, transform, bytes, errors
    (of the chosen model: terms, group_terms, fixed_max_code_error, adaptive_max_code_error,
    adaptive_p999_code_error, relative_rms_error, model_bytes), curves (per group, the same
    with that group at each measured term count), met_target,
    capped_by_bytes, offgrid (or None), aerial (None, or terms, bytes, grid_max_code_error,
    grid_p999_code_error and reference: None or the segments against the physical path:
    segments, inscatter_max_code_error, inscatter_p999_code_error, fraction_max_code_error and
    fraction_p999_code_error (the same with the reference's own sky radiance: the aerial data's
    error alone), transmittance_max_abs_error, transmittance_max_tolerance_ratio) and seconds.
    """
    for name, v in (("precision", precision), ("transform", transform), ("column_groups", column_groups), ("codec", codec)):
        if not isinstance(v, str):
            raise ValueError(f"{name} must be a string, got {type(v).__name__}")
    paths = [table_path] if isinstance(table_path, (str, bytes, os.PathLike)) else list(table_path)
    return _skysvd.compress(
        [os.fspath(p) for p in paths],
        os.fspath(output_path),
        _scalar("max_error_codes", max_error_codes),
        None if terms is None else _count("terms", terms),
        precision,
        None if max_bytes is None else _count("max_bytes", max_bytes),
        transform,
        bool(row_weights),
        _count("offgrid_skies", offgrid_skies),
        _count("offgrid_directions", offgrid_directions),
        bool(aerial),
        None if aerial_terms is None else _count("aerial_terms", aerial_terms),
        _count("aerial_max_bytes", aerial_max_bytes),
        column_groups,
        codec,
    )


# The family bake (shards as independent jobs, optionally on a Dask cluster) builds on bake
# and compress above.
from .family import bake_family  # noqa: E402
