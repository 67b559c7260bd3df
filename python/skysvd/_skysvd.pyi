"""Type stubs of the native module skysvd._skysvd (python/src/lib.rs).

Low-level: array arguments are flat contiguous float64 arrays of equal length n, results
flat arrays that the package (skysvd/__init__.py) reshapes. Use the package's API instead.
"""

from os import PathLike
from typing import Any, Dict, List, Optional, Tuple, Union

import numpy as np
import numpy.typing as npt

_F64 = npt.NDArray[np.float64]
_F32 = npt.NDArray[np.float32]
_Path = Union[str, PathLike[str]]

PRESETS: List[str]
PAPER_MODEL_BYTES: int
AERIAL_MODEL_BYTES: int
DEFAULT_AERIAL_GRID: Tuple[int, int, int]
EXPOSURE_PERCENTILE: float
LUMINOUS_EFFICACY_LM_PER_W: float
SRGB_LUMINANCE_WEIGHTS: List[float]

class FormatError(OSError): ...

class Model:
    @staticmethod
    def load(path: _Path) -> Model: ...
    @staticmethod
    def from_bytes(data: bytes, name: str = "<bytes>") -> Model: ...
    terms: int
    precision: str
    transform: str
    atmosphere_name: str
    atmosphere_hash: str
    # (visibility km, ozone DU, ground albedo) shown; None where undefined.
    conditions: Tuple[Optional[float], Optional[float], Optional[float]]
    condition_axes: List[Tuple[str, List[float]]]
    def with_conditions(
        self, visibility_km: Optional[float], ozone_du: Optional[float], ground_albedo: Optional[float]
    ) -> Model: ...
    altitude_count: int
    altitude_min_m: float
    altitude_max_m: float
    sun_elevation_count: int
    sun_elevation_min_deg: float
    sun_elevation_max_deg: float
    azimuth_count: int
    elevation_count: int
    bottom_radius_m: float
    top_radius_m: float
    sun_angular_radius_deg: float
    sun_limb_darkening_u: float
    sun_effective_solid_angle_sr: float
    toa_irradiance_rgb: Tuple[float, float, float]
    # (terms, azimuths, elevations, distances) of the aerial perspective, or None.
    aerial: Optional[Tuple[int, int, int, int]]
    def altitudes_m(self) -> _F64: ...
    def sun_elevations_deg(self) -> _F64: ...
    def sky_map(self, altitude_m: float, sun_elevation_deg: float) -> _F32: ...
    def sky_map_axes(self, altitude_m: float) -> Tuple[_F64, _F64]: ...
    def radiance(
        self, altitude_m: _F64, sun_elevation_deg: _F64, view_azimuth_deg: _F64, view_elevation_deg: _F64
    ) -> _F32: ...
    def sun(self, what: str, altitude_m: _F64, sun_elevation_deg: _F64) -> _F32: ...
    def irradiance(
        self, altitude_m: _F64, sun_elevation_deg: _F64, sun_azimuth_deg: _F64, normal: _F64
    ) -> _F32: ...
    def sh9(self, altitude_m: _F64, sun_elevation_deg: _F64, sun_azimuth_deg: _F64) -> _F32: ...
    def aerial_perspective(
        self,
        altitude_m: _F64,
        sun_elevation_deg: _F64,
        view_azimuth_deg: _F64,
        view_elevation_deg: _F64,
        distance_m: _F64,
    ) -> Tuple[_F32, _F32]: ...
    def surface_light(
        self, altitude_m: _F64, sun_elevation_deg: _F64, sun_azimuth_deg: _F64, normal: _F64
    ) -> Tuple[_F32, _F32, _F32]: ...
    def l98(self, altitude_m: _F64, sun_elevation_deg: _F64) -> _F64: ...
    def render(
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
        ev100: Optional[float],
        sun_disc: bool,
    ) -> npt.NDArray[np.uint8]: ...
    def render_linear(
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
        sun_disc: bool,
    ) -> _F32: ...

class Table:
    @staticmethod
    def load(path: _Path) -> Table: ...
    atmosphere_name: str
    atmosphere_toml: str
    channels: List[str]
    toa_irradiance: List[float]
    def altitudes_m(self) -> _F64: ...
    def sun_elevations_deg(self) -> _F64: ...
    def radiance(self) -> _F32: ...
    def sun_transmittance(self) -> _F32: ...

class Reference:
    def __init__(
        self,
        atmosphere: str = "earth",
        orders: Optional[int] = None,
        conditions: Tuple[Optional[float], Optional[float], Optional[float]] = (None, None, None),
    ) -> None: ...
    atmosphere_name: str
    top_altitude_m: float
    wavelengths_nm: List[float]
    scattering_orders: int
    def radiance(
        self,
        altitude_m: _F64,
        sun_elevation_deg: _F64,
        view_azimuth_deg: _F64,
        view_elevation_deg: _F64,
        wavelengths_nm: Optional[List[float]] = None,
    ) -> _F64: ...
    def sun_radiance(
        self, altitude_m: _F64, sun_elevation_deg: _F64, wavelengths_nm: Optional[List[float]] = None
    ) -> _F64: ...
    def aerial_perspective(
        self,
        altitude_m: _F64,
        sun_elevation_deg: _F64,
        view_azimuth_deg: _F64,
        view_elevation_deg: _F64,
        distance_m: _F64,
        wavelengths_nm: Optional[List[float]] = None,
    ) -> Tuple[_F64, _F64]: ...

def display_code(x: _F64) -> npt.NDArray[np.uint8]: ...
def exposure_from_ev100(ev100: _F64) -> _F64: ...
def sh9_irradiance(sh: _F64, normal: _F64) -> _F32: ...
def bake(
    output_path: _Path,
    atmosphere_name: str,
    orders: Optional[int],
    conditions: Tuple[Optional[float], Optional[float], Optional[float]],
    altitudes: int,
    altitude_min_m: float,
    altitude_max_m: float,
    sun_elevations: int,
    sun_min_deg: float,
    sun_max_deg: float,
    azimuths: int,
    elevations: int,
    channels: str,
    aerial_grid: Optional[Tuple[int, int, int]],
) -> Dict[str, Any]: ...
def compress(
    table_paths: List[_Path],
    output_path: _Path,
    max_error_codes: float,
    terms: Optional[int],
    precision: str,
    max_bytes: Optional[int],
    transform: str,
    row_weights: bool,
    offgrid_skies: int,
    offgrid_directions: int,
    aerial: bool,
    aerial_terms: Optional[int],
    aerial_max_bytes: int,
    column_groups: str,
    codec: str,
) -> Dict[str, Any]: ...
