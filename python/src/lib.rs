//! Python bindings of skysvd (`skysvd._skysvd`): thin pyo3 wrappers over the runtime (model,
//! sky maps, sun, lighting, display, renderer) and the solver (bake, compress, reference sky).
//!
//! Every rule lives in the Rust library; this module only converts units (degrees at the
//! Python surface, radians inside), moves arrays, groups queries by sky and releases the GIL
//! around long work. The Python package (`python/skysvd/__init__.py`) broadcasts arguments,
//! checks them for NaN and shape, and passes flat contiguous float64 arrays of equal length.
//! Errors map to Python exceptions: invalid values → `ValueError`, file I/O → `OSError` (its
//! `FileNotFoundError`/`PermissionError` subclasses where they fit), malformed or truncated
//! files → `skysvd.FormatError` (an `OSError`). Nothing here panics on bad input.

use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1};
use pyo3::create_exception;
use pyo3::exceptions::{
    PyFileNotFoundError, PyOSError, PyPermissionError, PyRuntimeError, PyValueError,
};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;
use skysvd::atmosphere::AtmosphereConfig;
use skysvd::conditions::Conditions;
use skysvd::model::{SkyMap, SkyModel};
use skysvd::progress::Silent;
use skysvd::sky::SkyEngine;
use std::collections::HashMap;
use std::ops::Range;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::Instant;

create_exception!(
    skysvd,
    FormatError,
    PyOSError,
    "A model or table file that is not what it claims to be: malformed, truncated, of another \
     format or version. A subclass of OSError."
);

/// The Python exception of a library error, with the library's message.
fn py_err(e: skysvd::Error) -> PyErr {
    use skysvd::Error;
    let message = e.to_string();
    match e {
        Error::Io { path, source } => {
            // (errno, strerror, filename) as Python's own OSErrors carry them.
            let filename = path.display().to_string();
            let args = (
                source.raw_os_error().unwrap_or(0),
                source.to_string(),
                filename,
            );
            match source.kind() {
                std::io::ErrorKind::NotFound => PyFileNotFoundError::new_err(args),
                std::io::ErrorKind::PermissionDenied => PyPermissionError::new_err(args),
                _ if source.raw_os_error().is_some() => PyOSError::new_err(args),
                _ => PyOSError::new_err(message),
            }
        }
        Error::Format { .. } => FormatError::new_err(message),
        Error::InvalidInput { .. } | Error::Config { .. } => PyValueError::new_err(message),
        Error::Other(_) => PyRuntimeError::new_err(message),
    }
}

fn value_error(message: impl Into<String>) -> PyErr {
    PyValueError::new_err(message.into())
}

/// A flat float64 array as an owned vector (owned: the GIL is released while it is read).
fn owned(a: &PyReadonlyArray1<'_, f64>) -> PyResult<Vec<f64>> {
    Ok(a.as_slice()?.to_vec())
}

/// Owned copies of equally long flat arrays; `names` name them in the error.
fn equal_length<const N: usize>(
    arrays: [&PyReadonlyArray1<'_, f64>; N],
    names: [&str; N],
) -> PyResult<[Vec<f64>; N]> {
    let mut out: [Vec<f64>; N] = std::array::from_fn(|_| Vec::new());
    for (k, a) in arrays.iter().enumerate() {
        out[k] = owned(a)?;
    }
    let n = out[0].len();
    for k in 1..N {
        if out[k].len() != n {
            return Err(value_error(format!(
                "{} has {} values but {} has {n}",
                names[k],
                out[k].len(),
                names[0]
            )));
        }
    }
    Ok(out)
}

fn degrees_to_radians(v: &[f64]) -> Vec<f64> {
    v.iter().map(|d| d.to_radians()).collect()
}

/// Queries per lookup task when one sky answers many.
const CHUNK: usize = 4096;

/// Answers `n` queries by sky: sorts them by (altitude, sun elevation), reconstructs each
/// distinct sky map once, and calls `answer(map, indices, out)` for the queries of that sky
/// (`indices` into the inputs, `out` their results, in the same order). Skies run in parallel.
fn by_sky<O, F>(
    model: &SkyModel,
    altitude_m: &[f64],
    sun_elevation_rad: &[f64],
    answer: F,
) -> Vec<O>
where
    O: Send + Copy + Default,
    F: Fn(&SkyMap, &[usize], &mut [O]) + Sync,
{
    by_frame(
        altitude_m,
        sun_elevation_rad,
        |h, sun| model.sky_map(h, sun),
        answer,
    )
}

/// As [`by_sky`], with `frame(altitude, sun elevation)` building what the queries of one sky
/// share (a sky map, or a sky map and its aerial volume).
fn by_frame<R, O, F>(
    altitude_m: &[f64],
    sun_elevation_rad: &[f64],
    frame: impl Fn(f64, f64) -> R + Sync,
    answer: F,
) -> Vec<O>
where
    O: Send + Copy + Default,
    F: Fn(&R, &[usize], &mut [O]) + Sync,
{
    let n = altitude_m.len();
    let mut order: Vec<usize> = (0..n).collect();
    order.par_sort_unstable_by(|&a, &b| {
        altitude_m[a]
            .total_cmp(&altitude_m[b])
            .then(sun_elevation_rad[a].total_cmp(&sun_elevation_rad[b]))
    });
    let mut groups: Vec<Range<usize>> = vec![];
    let same = |a: usize, b: usize| {
        altitude_m[a].to_bits() == altitude_m[b].to_bits()
            && sun_elevation_rad[a].to_bits() == sun_elevation_rad[b].to_bits()
    };
    for k in 0..n {
        match groups.last_mut() {
            Some(g) if same(order[g.start], order[k]) => g.end = k + 1,
            _ => groups.push(k..k + 1),
        }
    }
    let mut sorted = vec![O::default(); n];
    let mut parts = Vec::with_capacity(groups.len());
    let mut rest = &mut sorted[..];
    for g in &groups {
        let (head, tail) = rest.split_at_mut(g.len());
        parts.push((g.clone(), head));
        rest = tail;
    }
    parts.into_par_iter().for_each(|(g, out)| {
        let first = order[g.start];
        let shared = frame(altitude_m[first], sun_elevation_rad[first]);
        answer(&shared, &order[g], out);
    });
    let mut out = vec![O::default(); n];
    for (k, &i) in order.iter().enumerate() {
        out[i] = sorted[k];
    }
    out
}

/// `f(frame, query)` for every query of one sky, in parallel chunks.
fn each<R: Sync, O: Send>(
    frame: &R,
    indices: &[usize],
    out: &mut [O],
    f: impl Fn(&R, usize) -> O + Sync,
) {
    out.par_chunks_mut(CHUNK)
        .zip(indices.par_chunks(CHUNK))
        .for_each(|(o, i)| {
            for (o, &k) in o.iter_mut().zip(i) {
                *o = f(frame, k);
            }
        });
}

/// A flat numpy array handed to Python.
type Flat<'py, T> = Bound<'py, PyArray1<T>>;

fn flat3(v: Vec<[f32; 3]>) -> Vec<f32> {
    v.into_flattened()
}

/// A loaded compressed sky model (`.skysvd`). Angles in degrees at this surface.
#[pyclass(frozen, module = "skysvd._skysvd")]
struct Model {
    inner: SkyModel,
}

#[pymethods]
impl Model {
    /// Reads a `.skysvd` file.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let inner = py.detach(|| SkyModel::load(&path)).map_err(py_err)?;
        Ok(Model { inner })
    }

    /// Decodes the bytes of a `.skysvd` file; `name` names it in errors.
    #[staticmethod]
    #[pyo3(signature = (data, name = "<bytes>"))]
    fn from_bytes(data: &[u8], name: &str) -> PyResult<Self> {
        let inner = SkyModel::from_bytes(name, data.to_vec()).map_err(py_err)?;
        Ok(Model { inner })
    }

    #[getter]
    fn terms(&self) -> usize {
        self.inner.terms()
    }
    /// The column groups: (first elevation row, rows, terms) per band.
    #[getter]
    fn column_groups(&self) -> Vec<(usize, usize, usize)> {
        self.inner
            .groups
            .iter()
            .map(|g| (g.first_row, g.rows, g.terms))
            .collect()
    }
    #[getter]
    fn precision(&self) -> &'static str {
        self.inner.precision.name()
    }
    #[getter]
    fn transform(&self) -> &'static str {
        self.inner.transform.name()
    }
    #[getter]
    fn atmosphere_name(&self) -> String {
        self.inner.atmosphere_name.clone()
    }
    #[getter]
    fn atmosphere_hash(&self) -> String {
        format!("{:016x}", self.inner.atmosphere_hash)
    }
    /// (visibility km, ozone DU, ground albedo) the model shows, None where undefined.
    #[getter]
    fn conditions(&self) -> (Option<f64>, Option<f64>, Option<f64>) {
        let [v, o, a] = self.inner.conditions.values();
        (v, o, a)
    }
    /// A family's condition axes: (name, baked values) each; empty for one atmosphere.
    #[getter]
    fn condition_axes(&self) -> Vec<(&'static str, Vec<f64>)> {
        self.inner
            .condition_grid
            .axes
            .iter()
            .map(|a| (a.name(), a.values.clone()))
            .collect()
    }
    /// The model at other conditions (`SkyModel::set_conditions`; None keeps a value).
    #[pyo3(signature = (visibility_km, ozone_du, ground_albedo))]
    fn with_conditions(
        &self,
        visibility_km: Option<f64>,
        ozone_du: Option<f64>,
        ground_albedo: Option<f64>,
    ) -> PyResult<Model> {
        let mut inner = self.inner.clone();
        inner
            .set_conditions(&Conditions::from_values([
                visibility_km,
                ozone_du,
                ground_albedo,
            ]))
            .map_err(py_err)?;
        Ok(Model { inner })
    }
    #[getter]
    fn altitude_count(&self) -> usize {
        self.inner.axes.altitude_count
    }
    #[getter]
    fn altitude_min_m(&self) -> f64 {
        self.inner.axes.altitude_min_m
    }
    #[getter]
    fn altitude_max_m(&self) -> f64 {
        self.inner.axes.altitude_max_m
    }
    #[getter]
    fn sun_elevation_count(&self) -> usize {
        self.inner.axes.sun_elevation_count
    }
    #[getter]
    fn sun_elevation_min_deg(&self) -> f64 {
        self.inner.axes.sun_elevation_min_rad.to_degrees()
    }
    #[getter]
    fn sun_elevation_max_deg(&self) -> f64 {
        self.inner.axes.sun_elevation_max_rad.to_degrees()
    }
    #[getter]
    fn azimuth_count(&self) -> usize {
        self.inner.axes.azimuth_count
    }
    #[getter]
    fn elevation_count(&self) -> usize {
        self.inner.axes.elevation_count
    }
    #[getter]
    fn bottom_radius_m(&self) -> f64 {
        self.inner.axes.bottom_radius_m
    }
    #[getter]
    fn top_radius_m(&self) -> f64 {
        self.inner.top_radius_m
    }
    #[getter]
    fn sun_angular_radius_deg(&self) -> f64 {
        self.inner.sun.angular_radius_rad.to_degrees()
    }
    #[getter]
    fn sun_limb_darkening_u(&self) -> f64 {
        self.inner.sun.limb_darkening_u
    }
    #[getter]
    fn sun_effective_solid_angle_sr(&self) -> f64 {
        self.inner.sun.effective_solid_angle_sr()
    }
    #[getter]
    fn toa_irradiance_rgb(&self) -> (f64, f64, f64) {
        let t = self.inner.toa_irradiance_rgb;
        (t[0], t[1], t[2])
    }
    /// (terms, azimuths, elevations, distances) of the aerial perspective, or None.
    #[getter]
    fn aerial(&self) -> Option<(usize, usize, usize, usize)> {
        self.inner.aerial.as_ref().map(|a| {
            let x = &a.axes;
            (
                a.terms,
                x.azimuth_count,
                x.elevation_count,
                x.distance_count,
            )
        })
    }

    /// Altitudes of the model's grid, m.
    fn altitudes_m<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let a = &self.inner.axes;
        PyArray1::from_vec(py, (0..a.altitude_count).map(|i| a.altitude_m(i)).collect())
    }

    /// Sun elevations of the model's grid, degrees.
    fn sun_elevations_deg<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let a = &self.inner.axes;
        PyArray1::from_vec(
            py,
            (0..a.sun_elevation_count)
                .map(|i| a.sun_elevation_rad(i).to_degrees())
                .collect(),
        )
    }

    /// Sky map `[elevation row][azimuth column][rgb]`, float32 (ne, nz, 3).
    fn sky_map<'py>(
        &self,
        py: Python<'py>,
        altitude_m: f64,
        sun_elevation_deg: f64,
    ) -> PyResult<Bound<'py, PyAny>> {
        let a = self.inner.axes;
        let map = self
            .inner
            .sky_map(altitude_m, sun_elevation_deg.to_radians());
        Ok(PyArray1::from_vec(py, map.values)
            .reshape([a.elevation_count, a.azimuth_count, 3])?
            .into_any())
    }

    /// (row elevations, degrees; column relative azimuths, degrees) of the sky map at an
    /// altitude (clamped to the axis, as `sky_map` clamps it).
    fn sky_map_axes<'py>(
        &self,
        py: Python<'py>,
        altitude_m: f64,
    ) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>) {
        let a = &self.inner.axes;
        let h = skysvd::axes::clamp_altitude(a, altitude_m);
        let elevations = (0..a.elevation_count)
            .map(|j| a.elevation_rad(j, h).to_degrees())
            .collect();
        let azimuths = (0..a.azimuth_count)
            .map(|i| a.azimuth_rad(i).to_degrees())
            .collect();
        (
            PyArray1::from_vec(py, elevations),
            PyArray1::from_vec(py, azimuths),
        )
    }

    /// Radiance for n queries (flat arrays), float32 (3n,).
    fn radiance<'py>(
        &self,
        py: Python<'py>,
        altitude_m: PyReadonlyArray1<'py, f64>,
        sun_elevation_deg: PyReadonlyArray1<'py, f64>,
        view_azimuth_deg: PyReadonlyArray1<'py, f64>,
        view_elevation_deg: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let [h, sun, az, el] = equal_length(
            [
                &altitude_m,
                &sun_elevation_deg,
                &view_azimuth_deg,
                &view_elevation_deg,
            ],
            [
                "altitude_m",
                "sun_elevation_deg",
                "view_azimuth_deg",
                "view_elevation_deg",
            ],
        )?;
        let out = py.detach(|| {
            let (sun, az, el) = (
                degrees_to_radians(&sun),
                degrees_to_radians(&az),
                degrees_to_radians(&el),
            );
            flat3(by_sky(&self.inner, &h, &sun, |map, idx, out| {
                each(map, idx, out, |map, k| map.radiance(az[k], el[k]))
            }))
        });
        Ok(PyArray1::from_vec(py, out))
    }

    /// Sun-disc centre radiance, irradiance or transmittance (`what`) for n queries, (3n,).
    fn sun<'py>(
        &self,
        py: Python<'py>,
        what: &str,
        altitude_m: PyReadonlyArray1<'py, f64>,
        sun_elevation_deg: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let [h, sun] = equal_length(
            [&altitude_m, &sun_elevation_deg],
            ["altitude_m", "sun_elevation_deg"],
        )?;
        let m = &self.inner;
        let f: fn(&SkyModel, f64, f64) -> [f32; 3] = match what {
            "radiance" => SkyModel::sun_radiance,
            "irradiance" => SkyModel::sun_irradiance,
            "transmittance" => SkyModel::sun_transmittance,
            _ => {
                return Err(value_error(format!(
                    "sun quantity '{what}' (expected radiance, irradiance or transmittance)"
                )))
            }
        };
        let out: Vec<[f32; 3]> = h
            .iter()
            .zip(&sun)
            .map(|(h, s)| f(m, *h, s.to_radians()))
            .collect();
        Ok(PyArray1::from_vec(py, flat3(out)))
    }

    /// Sky irradiance on world normals (flat (3n,) x east, y north, z up), (3n,).
    fn irradiance<'py>(
        &self,
        py: Python<'py>,
        altitude_m: PyReadonlyArray1<'py, f64>,
        sun_elevation_deg: PyReadonlyArray1<'py, f64>,
        sun_azimuth_deg: PyReadonlyArray1<'py, f64>,
        normal: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let [h, sun, sun_az] = equal_length(
            [&altitude_m, &sun_elevation_deg, &sun_azimuth_deg],
            ["altitude_m", "sun_elevation_deg", "sun_azimuth_deg"],
        )?;
        let normal = owned(&normal)?;
        if normal.len() != 3 * h.len() {
            return Err(value_error(format!(
                "normal has {} values, expected 3 per query ({})",
                normal.len(),
                3 * h.len()
            )));
        }
        let out = py.detach(|| {
            let (sun, sun_az) = (degrees_to_radians(&sun), degrees_to_radians(&sun_az));
            flat3(by_sky(&self.inner, &h, &sun, |map, idx, out| {
                each(map, idx, out, |map, k| {
                    let n = [normal[3 * k], normal[3 * k + 1], normal[3 * k + 2]];
                    map.irradiance(n, sun_az[k])
                })
            }))
        });
        Ok(PyArray1::from_vec(py, out))
    }

    /// Order-2 SH coefficients for n queries, (27n,) = n × 9 × 3.
    fn sh9<'py>(
        &self,
        py: Python<'py>,
        altitude_m: PyReadonlyArray1<'py, f64>,
        sun_elevation_deg: PyReadonlyArray1<'py, f64>,
        sun_azimuth_deg: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let [h, sun, sun_az] = equal_length(
            [&altitude_m, &sun_elevation_deg, &sun_azimuth_deg],
            ["altitude_m", "sun_elevation_deg", "sun_azimuth_deg"],
        )?;
        let out: Vec<[[f32; 3]; 9]> = py.detach(|| {
            let (sun, sun_az) = (degrees_to_radians(&sun), degrees_to_radians(&sun_az));
            by_sky(&self.inner, &h, &sun, |map, idx, out| {
                each(map, idx, out, |map, k| map.sh9(sun_az[k]))
            })
        });
        Ok(PyArray1::from_vec(
            py,
            out.into_flattened().into_flattened(),
        ))
    }

    /// In-scatter (W·m⁻²·sr⁻¹) and transmittance of n view segments, two (3n,) arrays: each
    /// distinct (altitude, sun elevation) reconstructs its sky map and aerial volume once
    /// (`AerialVolume::aerial_perspective`). Distances ≥ 0, +∞ the whole ray.
    fn aerial_perspective<'py>(
        &self,
        py: Python<'py>,
        altitude_m: PyReadonlyArray1<'py, f64>,
        sun_elevation_deg: PyReadonlyArray1<'py, f64>,
        view_azimuth_deg: PyReadonlyArray1<'py, f64>,
        view_elevation_deg: PyReadonlyArray1<'py, f64>,
        distance_m: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<(Flat<'py, f32>, Flat<'py, f32>)> {
        let [h, sun, az, el, d] = equal_length(
            [
                &altitude_m,
                &sun_elevation_deg,
                &view_azimuth_deg,
                &view_elevation_deg,
                &distance_m,
            ],
            [
                "altitude_m",
                "sun_elevation_deg",
                "view_azimuth_deg",
                "view_elevation_deg",
                "distance_m",
            ],
        )?;
        self.require_aerial()?;
        let m = &self.inner;
        let out: Vec<([f32; 3], [f32; 3])> = py.detach(|| {
            let (sun, az, el) = (
                degrees_to_radians(&sun),
                degrees_to_radians(&az),
                degrees_to_radians(&el),
            );
            // (The volume is always there: the model's aerial perspective was checked above.)
            let frame = |h, sun| {
                (
                    m.sky_map(h, sun),
                    m.aerial_volume(h, sun).unwrap_or_default(),
                )
            };
            by_frame(&h, &sun, frame, |shared, idx, out| {
                each(shared, idx, out, |(map, volume), k| {
                    let ap = volume.aerial_perspective(map, az[k], el[k], d[k]);
                    (ap.inscatter, ap.transmittance)
                })
            })
        });
        let (inscatter, transmittance): (Vec<[f32; 3]>, Vec<[f32; 3]>) = out.into_iter().unzip();
        Ok((
            PyArray1::from_vec(py, flat3(inscatter)),
            PyArray1::from_vec(py, flat3(transmittance)),
        ))
    }

    /// Light on surface points at their own altitude for n queries (`SkyModel::surface_light`):
    /// sun transmittance, sun irradiance facing the sun and sky irradiance on world normals
    /// (flat (3n,)), three (3n,) arrays.
    fn surface_light<'py>(
        &self,
        py: Python<'py>,
        altitude_m: PyReadonlyArray1<'py, f64>,
        sun_elevation_deg: PyReadonlyArray1<'py, f64>,
        sun_azimuth_deg: PyReadonlyArray1<'py, f64>,
        normal: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<(Flat<'py, f32>, Flat<'py, f32>, Flat<'py, f32>)> {
        let [h, sun, sun_az] = equal_length(
            [&altitude_m, &sun_elevation_deg, &sun_azimuth_deg],
            ["altitude_m", "sun_elevation_deg", "sun_azimuth_deg"],
        )?;
        let normal = owned(&normal)?;
        if normal.len() != 3 * h.len() {
            return Err(value_error(format!(
                "normal has {} values, expected 3 per query ({})",
                normal.len(),
                3 * h.len()
            )));
        }
        self.require_aerial()?;
        let m = &self.inner;
        let out = py.detach(|| {
            (0..h.len())
                .into_par_iter()
                .map(|k| {
                    let light = m.surface_light(h[k], sun[k].to_radians())?;
                    let n = [normal[3 * k], normal[3 * k + 1], normal[3 * k + 2]];
                    Ok([
                        light.sun_transmittance,
                        light.sun_irradiance,
                        light.sky_irradiance(n, sun_az[k].to_radians()),
                    ])
                })
                .collect::<skysvd::Result<Vec<[[f32; 3]; 3]>>>()
        });
        let out = out.map_err(py_err)?;
        let part = |i: usize| PyArray1::from_vec(py, out.iter().flat_map(|q| q[i]).collect());
        Ok((part(0), part(1), part(2)))
    }

    /// The auto-exposure key L98 (W·m⁻²·sr⁻¹ of luminance weight Y) for n queries, (n,).
    fn l98<'py>(
        &self,
        py: Python<'py>,
        altitude_m: PyReadonlyArray1<'py, f64>,
        sun_elevation_deg: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        use skysvd::display::{sky_percentile, EXPOSURE_PERCENTILE};
        let [h, sun] = equal_length(
            [&altitude_m, &sun_elevation_deg],
            ["altitude_m", "sun_elevation_deg"],
        )?;
        let out = py.detach(|| {
            let sun = degrees_to_radians(&sun);
            by_sky(&self.inner, &h, &sun, |map, _, out| {
                let key = sky_percentile(
                    &map.axes,
                    map.altitude_m,
                    &map.values,
                    3,
                    EXPOSURE_PERCENTILE,
                );
                out.iter_mut().for_each(|o| *o = key);
            })
        });
        Ok(PyArray1::from_vec(py, out))
    }

    /// A display frame, uint8 (height, width, 3); `ev100` None = auto exposure.
    // One argument per keyword of the Python method.
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (altitude_m, sun_elevation_deg, sun_azimuth_deg, yaw_deg, pitch_deg,
        fov_deg, projection, width, height, ev100, sun_disc))]
    fn render<'py>(
        &self,
        py: Python<'py>,
        altitude_m: f64,
        sun_elevation_deg: f64,
        sun_azimuth_deg: f64,
        yaw_deg: f64,
        pitch_deg: f64,
        fov_deg: f64,
        projection: &str,
        width: i64,
        height: i64,
        ev100: Option<f64>,
        sun_disc: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        use skysvd::render::{render_display_into, DisplayCurve, Exposure, Kernel};
        let (scene, camera) = self.view(
            altitude_m,
            sun_elevation_deg,
            sun_azimuth_deg,
            yaw_deg,
            pitch_deg,
            fov_deg,
            projection,
            width,
            height,
            sun_disc,
        )?;
        let exposure = match ev100 {
            None => Exposure::Auto,
            Some(ev) if ev.is_finite() => Exposure::Ev100(ev),
            Some(ev) => return Err(value_error(format!("EV100 {ev} is not a finite number"))),
        };
        let frame = py
            .detach(|| {
                let map = self
                    .inner
                    .sky_map(altitude_m, sun_elevation_deg.to_radians());
                let mut frame = vec![];
                render_display_into(
                    &map,
                    &scene,
                    &camera,
                    exposure.scale(&map),
                    &DisplayCurve::new(),
                    Kernel::Auto,
                    &mut frame,
                )
                .map(|_| frame)
            })
            .map_err(py_err)?;
        Ok(PyArray1::from_vec(py, frame.into_flattened())
            .reshape([camera.height, camera.width, 3])?
            .into_any())
    }

    /// A linear frame (radiance, W·m⁻²·sr⁻¹), float32 (height, width, 3).
    // One argument per keyword of the Python method.
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (altitude_m, sun_elevation_deg, sun_azimuth_deg, yaw_deg, pitch_deg,
        fov_deg, projection, width, height, sun_disc))]
    fn render_linear<'py>(
        &self,
        py: Python<'py>,
        altitude_m: f64,
        sun_elevation_deg: f64,
        sun_azimuth_deg: f64,
        yaw_deg: f64,
        pitch_deg: f64,
        fov_deg: f64,
        projection: &str,
        width: i64,
        height: i64,
        sun_disc: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (scene, camera) = self.view(
            altitude_m,
            sun_elevation_deg,
            sun_azimuth_deg,
            yaw_deg,
            pitch_deg,
            fov_deg,
            projection,
            width,
            height,
            sun_disc,
        )?;
        let pixels = py
            .detach(|| {
                let map = self
                    .inner
                    .sky_map(altitude_m, sun_elevation_deg.to_radians());
                skysvd::render::render_linear(&map, &scene, &camera)
            })
            .map_err(py_err)?;
        Ok(PyArray1::from_vec(py, pixels.into_flattened())
            .reshape([camera.height, camera.width, 3])?
            .into_any())
    }
}

impl Model {
    /// A `ValueError` unless the model carries an aerial perspective.
    fn require_aerial(&self) -> PyResult<()> {
        match self.inner.aerial {
            Some(_) => Ok(()),
            None => Err(value_error(
                "the model has no aerial perspective (bake it with an aerial_grid and \
                 compress it with aerial=True)",
            )),
        }
    }

    /// Scene and camera of a render, as `skysvd render` builds them for a model.
    #[allow(clippy::too_many_arguments)]
    fn view(
        &self,
        altitude_m: f64,
        sun_elevation_deg: f64,
        sun_azimuth_deg: f64,
        yaw_deg: f64,
        pitch_deg: f64,
        fov_deg: f64,
        projection: &str,
        width: i64,
        height: i64,
        sun_disc: bool,
    ) -> PyResult<(skysvd::render::Scene, skysvd::render::Camera)> {
        use skysvd::render::{Camera, Projection, Scene};
        for (name, v) in [
            ("altitude_m", altitude_m),
            ("sun_elevation_deg", sun_elevation_deg),
            ("sun_azimuth_deg", sun_azimuth_deg),
        ] {
            if !v.is_finite() {
                return Err(value_error(format!("{name} {v} is not a finite number")));
            }
        }
        let side = |v: i64| usize::try_from(v).unwrap_or(0);
        let camera = Camera {
            yaw_rad: yaw_deg.to_radians(),
            pitch_rad: pitch_deg.to_radians(),
            fov_rad: fov_deg.to_radians(),
            projection: Projection::parse(projection).map_err(py_err)?,
            width: side(width),
            height: side(height),
        };
        camera.validate().map_err(py_err)?;
        let sun_el = sun_elevation_deg.to_radians();
        let scene = Scene {
            sun_elevation_rad: sun_el,
            sun_azimuth_rad: sun_azimuth_deg.to_radians(),
            sun_radiance: if sun_disc {
                self.inner.sun_radiance(altitude_m, sun_el)
            } else {
                [0.0; 3]
            },
            sun_disc: self.inner.sun,
        };
        Ok((scene, camera))
    }
}

/// 8-bit display codes round(255 · sRGB(1 − e⁻ˣ)) of exposed values x, (n,).
#[pyfunction]
fn display_code<'py>(
    py: Python<'py>,
    x: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyArray1<u8>>> {
    let codes = x
        .as_slice()?
        .iter()
        .map(|v| skysvd::display::display_code(*v))
        .collect();
    Ok(PyArray1::from_vec(py, codes))
}

/// Exposure multipliers 683 / (1.2 · 2^EV100) of EV100 values, (n,).
#[pyfunction]
fn exposure_from_ev100<'py>(
    py: Python<'py>,
    ev100: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let k = ev100
        .as_slice()?
        .iter()
        .map(|v| skysvd::display::exposure_from_ev100(*v))
        .collect();
    Ok(PyArray1::from_vec(py, k))
}

/// Irradiance from SH coefficients (27 values, 9 × rgb) on n normals (3n,), (3n,).
#[pyfunction]
fn sh9_irradiance<'py>(
    py: Python<'py>,
    sh: PyReadonlyArray1<'py, f64>,
    normal: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyArray1<f32>>> {
    let sh = sh.as_slice()?;
    if sh.len() != 27 {
        return Err(value_error(format!(
            "sh has {} values, expected 9 x 3 = 27",
            sh.len()
        )));
    }
    let coefficients: [[f32; 3]; 9] =
        std::array::from_fn(|k| std::array::from_fn(|c| sh[3 * k + c] as f32));
    let normal = normal.as_slice()?;
    if normal.len() % 3 != 0 {
        return Err(value_error(format!(
            "normal has {} values, not a multiple of 3",
            normal.len()
        )));
    }
    let out: Vec<[f32; 3]> = normal
        .chunks_exact(3)
        .map(|n| skysvd::lighting::sh9_irradiance(&coefficients, [n[0], n[1], n[2]]))
        .collect();
    Ok(PyArray1::from_vec(py, flat3(out)))
}

/// The atmosphere of a preset or TOML file, limited to `orders` scattering orders, under
/// `conditions` (visibility km, ozone DU, ground albedo; None: the atmosphere's own).
fn atmosphere(
    name: &str,
    orders: Option<u32>,
    conditions: (Option<f64>, Option<f64>, Option<f64>),
) -> skysvd::Result<AtmosphereConfig> {
    let mut config = AtmosphereConfig::load(name)?;
    if let Some(orders) = orders {
        config.sampling.max_scattering_order = orders;
        config.validate(name)?;
    }
    let (v, o, a) = conditions;
    skysvd::conditions::apply(&Conditions::from_values([v, o, a]), &config, name)
}

/// Bakes a table (`skysvd bake`); returns a summary dict.
#[pyfunction]
#[pyo3(signature = (output_path, atmosphere_name, orders, conditions, altitudes, altitude_min_m,
    altitude_max_m, sun_elevations, sun_min_deg, sun_max_deg, azimuths, elevations, channels,
    aerial_grid))]
#[allow(clippy::too_many_arguments)]
fn bake<'py>(
    py: Python<'py>,
    output_path: PathBuf,
    atmosphere_name: &str,
    orders: Option<u32>,
    conditions: (Option<f64>, Option<f64>, Option<f64>),
    altitudes: usize,
    altitude_min_m: f64,
    altitude_max_m: f64,
    sun_elevations: usize,
    sun_min_deg: f64,
    sun_max_deg: f64,
    azimuths: usize,
    elevations: usize,
    channels: &str,
    aerial_grid: Option<(usize, usize, usize)>,
) -> PyResult<Bound<'py, PyDict>> {
    use skysvd::bake::BakeSettings;
    use skysvd::sky::SUN_ELEVATION_RANGE_RAD;
    use skysvd::table::ChannelSet;
    let config = atmosphere(atmosphere_name, orders, conditions).map_err(py_err)?;
    for (name, v) in [
        ("altitude_min_m", altitude_min_m),
        ("altitude_max_m", altitude_max_m),
        ("sun_min_deg", sun_min_deg),
        ("sun_max_deg", sun_max_deg),
    ] {
        if !v.is_finite() {
            return Err(value_error(format!("{name} {v} is not a finite number")));
        }
    }
    // The sun elevations a model is specified for (the reference's domain).
    let (lo, hi) = SUN_ELEVATION_RANGE_RAD;
    if sun_min_deg.to_radians() < lo - 1e-12 || sun_max_deg.to_radians() > hi + 1e-12 {
        return Err(value_error(format!(
            "sun elevations {sun_min_deg}..{sun_max_deg} degrees must lie in {}..={} degrees",
            lo.to_degrees(),
            hi.to_degrees()
        )));
    }
    let mut settings = BakeSettings::paper(config.bottom_radius_m);
    let a = &mut settings.axes;
    a.altitude_count = altitudes;
    a.altitude_min_m = altitude_min_m;
    a.altitude_max_m = altitude_max_m;
    a.sun_elevation_count = sun_elevations;
    a.sun_elevation_min_rad = sun_min_deg.to_radians();
    a.sun_elevation_max_rad = sun_max_deg.to_radians();
    a.azimuth_count = azimuths;
    a.elevation_count = elevations;
    settings.channels = ChannelSet::parse(channels).map_err(py_err)?;
    settings.axes.validate().map_err(py_err)?;
    settings.aerial = match aerial_grid {
        Some((azimuth_count, elevation_count, distance_count)) => {
            let grid = skysvd::aerial::AerialAxes {
                azimuth_count,
                elevation_count,
                distance_count,
            };
            grid.validate().map_err(py_err)?;
            Some(grid)
        }
        None => None,
    };
    let (table, solve, tabulate, write) = py
        .detach(|| -> skysvd::Result<_> {
            let start = Instant::now();
            let engine = SkyEngine::new(config, &Silent)?;
            let solve = start.elapsed();
            let table = skysvd::bake::bake(&engine, &settings, &Silent)?;
            let tabulate = start.elapsed() - solve;
            table.save(&output_path)?;
            Ok((table, solve, tabulate, start.elapsed() - solve - tabulate))
        })
        .map_err(py_err)?;
    let d = PyDict::new(py);
    d.set_item("path", output_path.display().to_string())?;
    d.set_item(
        "bytes",
        std::fs::metadata(&output_path).map_or(0, |m| m.len()),
    )?;
    d.set_item("atmosphere", &table.atmosphere_name)?;
    d.set_item("channels", table.channels.names())?;
    d.set_item("entries", table.radiance.len())?;
    let (min, max) = table
        .radiance
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(*v), hi.max(*v))
        });
    d.set_item("radiance_min", min)?;
    d.set_item("radiance_max", max)?;
    match &table.aerial {
        Some(x) => {
            let a = PyDict::new(py);
            a.set_item("azimuths", x.axes.azimuth_count)?;
            a.set_item("elevations", x.axes.elevation_count)?;
            a.set_item("distances", x.axes.distance_count)?;
            a.set_item("fractions", x.fraction.len())?;
            d.set_item("aerial", a)?;
        }
        None => d.set_item("aerial", py.None())?,
    }
    d.set_item("solve_s", solve.as_secs_f64())?;
    d.set_item("tabulate_s", tabulate.as_secs_f64())?;
    d.set_item("write_s", write.as_secs_f64())?;
    Ok(d)
}

fn term_errors<'py>(py: Python<'py>, e: &skysvd::eval::TermErrors) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("terms", e.terms)?;
    d.set_item("group_terms", e.group_terms.clone())?;
    d.set_item("model_bytes", e.model_bytes)?;
    d.set_item("fixed_max_code_error", e.fixed_max_code_error)?;
    d.set_item("adaptive_max_code_error", e.adaptive_max_code_error)?;
    d.set_item("adaptive_p999_code_error", e.adaptive_p999_code_error)?;
    d.set_item("relative_rms_error", e.relative_rms_error)?;
    Ok(d)
}

/// Compresses a table, or a family's shards, into a model (`skysvd compress`); returns its
/// report as a dict.
#[pyfunction]
#[pyo3(signature = (table_paths, output_path, max_error_codes, terms, precision, max_bytes,
    transform, row_weights, offgrid_skies, offgrid_directions, aerial, aerial_terms,
    aerial_max_bytes, column_groups, codec))]
#[allow(clippy::too_many_arguments)]
fn compress<'py>(
    py: Python<'py>,
    table_paths: Vec<PathBuf>,
    output_path: PathBuf,
    max_error_codes: f64,
    terms: Option<usize>,
    precision: &str,
    max_bytes: Option<usize>,
    transform: &str,
    row_weights: bool,
    offgrid_skies: usize,
    offgrid_directions: usize,
    aerial: bool,
    aerial_terms: Option<usize>,
    aerial_max_bytes: usize,
    column_groups: &str,
    codec: &str,
) -> PyResult<Bound<'py, PyDict>> {
    use skysvd::aerial_compress::AerialSettings;
    use skysvd::compress::CompressSettings;
    use skysvd::model::{Codec, Precision, Transform};
    if terms == Some(0) {
        return Err(value_error("terms must be at least 1"));
    }
    if aerial_terms == Some(0) {
        return Err(value_error("aerial_terms must be at least 1"));
    }
    let mut settings = CompressSettings {
        max_code_error: max_error_codes,
        terms,
        precision: Precision::parse(precision).map_err(py_err)?,
        transform: Transform::parse(transform).map_err(py_err)?,
        max_bytes: max_bytes.filter(|b| *b > 0),
        equalise_rows: row_weights,
        aerial: aerial.then_some(AerialSettings {
            terms: aerial_terms,
            max_bytes: aerial_max_bytes,
            ..AerialSettings::default()
        }),
        codec: Codec::parse(codec).map_err(py_err)?,
        ..CompressSettings::default()
    };
    let (model, report, offgrid, seconds) = py
        .detach(|| -> skysvd::Result<_> {
            let start = Instant::now();
            let mut tables = table_paths
                .iter()
                .map(|p| skysvd::table::SkyTable::load(p))
                .collect::<skysvd::Result<Vec<_>>>()?;
            if tables.is_empty() {
                return Err(skysvd::Error::invalid("table_path", "no table given"));
            }
            settings.column_groups = skysvd::compress::parse_column_groups(
                column_groups,
                tables[0].axes.elevation_count,
            )?;
            let family = match tables.len() {
                1 => None,
                _ => {
                    let names: Vec<String> = table_paths
                        .iter()
                        .map(|p| p.display().to_string())
                        .collect();
                    Some(skysvd::family::gather(std::mem::take(&mut tables), &names)?)
                }
            };
            let (table, (model, report)) = match &family {
                Some(f) => (
                    f.default_shard(),
                    skysvd::compress::compress_family(f, &settings, &Silent)?,
                ),
                None => (
                    &tables[0],
                    skysvd::compress::compress(&tables[0], &settings, &Silent)?,
                ),
            };
            model.save(&output_path)?;
            let seconds = start.elapsed().as_secs_f64();
            // The off-grid check against the table's own atmosphere (a family's at its
            // default conditions), as the CLI runs it.
            let offgrid = if offgrid_skies > 0 {
                let config = table.atmosphere()?;
                let engine = SkyEngine::new(config, &Silent)?;
                let sky = skysvd::eval::offgrid_errors(
                    &model,
                    &engine,
                    offgrid_skies,
                    offgrid_directions,
                )?;
                let aerial = match model.aerial {
                    Some(_) => Some(skysvd::eval::aerial_errors(
                        &model,
                        &engine,
                        offgrid_skies,
                        offgrid_directions,
                    )?),
                    None => None,
                };
                Some((sky, aerial))
            } else {
                None
            };
            Ok((model, report, offgrid, seconds))
        })
        .map_err(py_err)?;
    let d = PyDict::new(py);
    d.set_item("path", output_path.display().to_string())?;
    d.set_item("terms", model.terms())?;
    d.set_item("precision", model.precision.name())?;
    d.set_item("transform", model.transform.name())?;
    d.set_item(
        "bytes",
        std::fs::metadata(&output_path).map_or(0, |m| m.len()),
    )?;
    d.set_item("errors", term_errors(py, &report.errors)?)?;
    let curves = report
        .curves
        .iter()
        .map(|c| {
            c.iter()
                .map(|e| term_errors(py, e))
                .collect::<PyResult<Vec<_>>>()
        })
        .collect::<PyResult<Vec<_>>>()?;
    d.set_item("curves", curves)?;
    d.set_item("met_target", report.met_target)?;
    d.set_item("capped_by_bytes", report.capped_by_bytes)?;
    let aerial_reference = match &offgrid {
        Some((_, Some(e))) => {
            let r = PyDict::new(py);
            r.set_item("segments", e.segments)?;
            r.set_item("inscatter_max_code_error", e.inscatter_max_code_error)?;
            r.set_item("inscatter_p999_code_error", e.inscatter_p999_code_error)?;
            r.set_item("fraction_max_code_error", e.fraction_max_code_error)?;
            r.set_item("fraction_p999_code_error", e.fraction_p999_code_error)?;
            r.set_item("transmittance_max_abs_error", e.transmittance_max_abs_error)?;
            r.set_item(
                "transmittance_max_tolerance_ratio",
                e.transmittance_max_tolerance_ratio,
            )?;
            r.into_any()
        }
        _ => py.None().into_bound(py),
    };
    match &report.aerial {
        Some(r) => {
            let a = PyDict::new(py);
            a.set_item("terms", r.terms)?;
            a.set_item("bytes", r.bytes)?;
            a.set_item("grid_max_code_error", r.grid_max_code_error)?;
            a.set_item("grid_p999_code_error", r.grid_p999_code_error)?;
            a.set_item("reference", aerial_reference)?;
            d.set_item("aerial", a)?;
        }
        None => d.set_item("aerial", py.None())?,
    }
    match offgrid.map(|(sky, _)| sky) {
        Some(o) => {
            let g = PyDict::new(py);
            g.set_item("skies", o.skies)?;
            g.set_item("directions_per_sky", o.directions_per_sky)?;
            g.set_item("adaptive_max_code_error", o.offgrid_adaptive_max_code_error)?;
            g.set_item(
                "adaptive_p999_code_error",
                o.offgrid_adaptive_p999_code_error,
            )?;
            g.set_item("relative_rms_error", o.offgrid_relative_rms_error)?;
            d.set_item("offgrid", g)?;
        }
        None => d.set_item("offgrid", py.None())?,
    }
    d.set_item("seconds", seconds)?;
    Ok(d)
}

/// A baked table (`.skytable`), read whole.
#[pyclass(frozen, module = "skysvd._skysvd")]
struct Table {
    inner: skysvd::table::SkyTable,
}

#[pymethods]
impl Table {
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let inner = py
            .detach(|| skysvd::table::SkyTable::load(&path))
            .map_err(py_err)?;
        Ok(Table { inner })
    }
    #[getter]
    fn atmosphere_name(&self) -> String {
        self.inner.atmosphere_name.clone()
    }
    #[getter]
    fn atmosphere_toml(&self) -> String {
        self.inner.atmosphere_toml.clone()
    }
    #[getter]
    fn channels(&self) -> Vec<String> {
        self.inner.channels.names()
    }
    #[getter]
    fn toa_irradiance(&self) -> Vec<f64> {
        self.inner.toa_irradiance.clone()
    }
    fn altitudes_m<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let a = &self.inner.axes;
        PyArray1::from_vec(py, (0..a.altitude_count).map(|i| a.altitude_m(i)).collect())
    }
    fn sun_elevations_deg<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let a = &self.inner.axes;
        PyArray1::from_vec(
            py,
            (0..a.sun_elevation_count)
                .map(|i| a.sun_elevation_rad(i).to_degrees())
                .collect(),
        )
    }
    /// Radiance `[altitude][sun][elevation row][azimuth column][channel]`, float32.
    fn radiance<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let a = &self.inner.axes;
        Ok(PyArray1::from_vec(py, self.inner.radiance.clone())
            .reshape([
                a.altitude_count,
                a.sun_elevation_count,
                a.elevation_count,
                a.azimuth_count,
                self.inner.channel_count(),
            ])?
            .into_any())
    }
    /// Sun transmittance `[altitude][sun][channel]`, float32.
    fn sun_transmittance<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let a = &self.inner.axes;
        Ok(PyArray1::from_vec(py, self.inner.sun_transmittance.clone())
            .reshape([
                a.altitude_count,
                a.sun_elevation_count,
                self.inner.channel_count(),
            ])?
            .into_any())
    }
}

/// The physical reference sky of an atmosphere (`skysvd query`): solved once, answering any
/// viewpoint, sun and direction.
#[pyclass(frozen, module = "skysvd._skysvd")]
struct Reference {
    name: String,
    config: AtmosphereConfig,
    engine: SkyEngine,
    /// Engines solved at requested wavelengths (as `query --wavelengths` solves), by the
    /// sorted wavelengths' bits.
    spectral: Mutex<HashMap<Vec<u64>, Arc<SkyEngine>>>,
}

impl Reference {
    /// The engine solved at `wavelengths_nm` and each requested wavelength's index in it.
    fn spectral_engine(
        &self,
        wavelengths_nm: &[f64],
    ) -> skysvd::Result<(Arc<SkyEngine>, Vec<usize>)> {
        for w in wavelengths_nm {
            if !w.is_finite() {
                return Err(skysvd::Error::invalid(
                    "wavelengths",
                    format!("{w} is not a wavelength"),
                ));
            }
        }
        if wavelengths_nm.is_empty() {
            return Err(skysvd::Error::invalid("wavelengths", "the list is empty"));
        }
        let mut sorted = wavelengths_nm.to_vec();
        sorted.sort_by(f64::total_cmp);
        sorted.dedup();
        let index = wavelengths_nm
            .iter()
            .map(|w| sorted.iter().position(|x| x == w).unwrap_or(0))
            .collect();
        let key: Vec<u64> = sorted.iter().map(|w| w.to_bits()).collect();
        if let Some(e) = self.cache().get(&key) {
            return Ok((e.clone(), index));
        }
        let mut config = self.config.clone();
        config.sampling.wavelengths_nm = sorted;
        config.validate(&self.name)?;
        let engine = Arc::new(SkyEngine::new(config, &Silent)?);
        self.cache().insert(key, engine.clone());
        Ok((engine, index))
    }

    fn cache(&self) -> std::sync::MutexGuard<'_, HashMap<Vec<u64>, Arc<SkyEngine>>> {
        // A poisoned lock only means another query failed mid-insert: the map is still valid.
        self.spectral
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }
}

#[pymethods]
impl Reference {
    #[new]
    #[pyo3(signature = (atmosphere = "earth", orders = None, conditions = (None, None, None)))]
    fn new(
        py: Python<'_>,
        atmosphere: &str,
        orders: Option<u32>,
        conditions: (Option<f64>, Option<f64>, Option<f64>),
    ) -> PyResult<Self> {
        let config = self::atmosphere(atmosphere, orders, conditions).map_err(py_err)?;
        let engine = py
            .detach(|| SkyEngine::new(config.clone(), &Silent))
            .map_err(py_err)?;
        Ok(Reference {
            name: atmosphere.to_string(),
            config,
            engine,
            spectral: Mutex::new(HashMap::new()),
        })
    }

    #[getter]
    fn atmosphere_name(&self) -> String {
        self.config.name.clone()
    }
    #[getter]
    fn top_altitude_m(&self) -> f64 {
        self.engine.top_altitude_m()
    }
    #[getter]
    fn wavelengths_nm(&self) -> Vec<f64> {
        self.config.sampling.wavelengths_nm.clone()
    }
    #[getter]
    fn scattering_orders(&self) -> u32 {
        self.engine.multiple.orders
    }

    /// Sky radiance for n views: linear sRGB (3n,), or spectral radiance at `wavelengths_nm`
    /// (k wavelengths: (kn,)), W·m⁻²·sr⁻¹(·nm⁻¹), as `skysvd query` computes it.
    #[pyo3(signature = (altitude_m, sun_elevation_deg, view_azimuth_deg, view_elevation_deg,
        wavelengths_nm = None))]
    fn radiance<'py>(
        &self,
        py: Python<'py>,
        altitude_m: PyReadonlyArray1<'py, f64>,
        sun_elevation_deg: PyReadonlyArray1<'py, f64>,
        view_azimuth_deg: PyReadonlyArray1<'py, f64>,
        view_elevation_deg: PyReadonlyArray1<'py, f64>,
        wavelengths_nm: Option<Vec<f64>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        use skysvd::scattering::Scratch;
        let [h, sun, az, el] = equal_length(
            [
                &altitude_m,
                &sun_elevation_deg,
                &view_azimuth_deg,
                &view_elevation_deg,
            ],
            [
                "altitude_m",
                "sun_elevation_deg",
                "view_azimuth_deg",
                "view_elevation_deg",
            ],
        )?;
        let views = self.views(&h, &sun, &az, &el)?;
        let out = py
            .detach(|| {
                self.with_engine(wavelengths_nm.as_deref(), |engine| {
                    views
                        .par_iter()
                        .map_init(Scratch::default, |scratch, view| {
                            engine.spectral_radiance(view, scratch)
                        })
                        .collect::<skysvd::Result<Vec<_>>>()
                })
            })
            .map_err(py_err)?;
        Ok(PyArray1::from_vec(py, out))
    }

    /// Radiance at the centre of the sun's disc for n viewpoints and suns: linear sRGB (3n,)
    /// or spectral at `wavelengths_nm` (kn,), W·m⁻²·sr⁻¹(·nm⁻¹). Altitudes clamp to the
    /// atmosphere; a sun below the planet's horizon gives zeros.
    #[pyo3(signature = (altitude_m, sun_elevation_deg, wavelengths_nm = None))]
    fn sun_radiance<'py>(
        &self,
        py: Python<'py>,
        altitude_m: PyReadonlyArray1<'py, f64>,
        sun_elevation_deg: PyReadonlyArray1<'py, f64>,
        wavelengths_nm: Option<Vec<f64>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let [h, sun] = equal_length(
            [&altitude_m, &sun_elevation_deg],
            ["altitude_m", "sun_elevation_deg"],
        )?;
        let out = py
            .detach(|| {
                self.with_engine(wavelengths_nm.as_deref(), |engine| {
                    Ok(h.par_iter()
                        .zip(&sun)
                        .map(|(h, s)| engine.sun_centre_radiance(*h, s.to_radians()))
                        .collect())
                })
            })
            .map_err(py_err)?;
        Ok(PyArray1::from_vec(py, out))
    }

    /// In-scatter and transmittance of n view segments of `distance_m` metres (+∞: the whole
    /// ray), as `skysvd query` with a `distance_m` column computes them
    /// (`SkyEngine::spectral_segment`): two (3n,) linear-sRGB arrays (the transmittance per
    /// channel by `spectrum::channel_transmittance`), or spectral at `wavelengths_nm`, (kn,)
    /// each.
    #[pyo3(signature = (altitude_m, sun_elevation_deg, view_azimuth_deg, view_elevation_deg,
        distance_m, wavelengths_nm = None))]
    // One argument per keyword of the Python method.
    #[allow(clippy::too_many_arguments)]
    fn aerial_perspective<'py>(
        &self,
        py: Python<'py>,
        altitude_m: PyReadonlyArray1<'py, f64>,
        sun_elevation_deg: PyReadonlyArray1<'py, f64>,
        view_azimuth_deg: PyReadonlyArray1<'py, f64>,
        view_elevation_deg: PyReadonlyArray1<'py, f64>,
        distance_m: PyReadonlyArray1<'py, f64>,
        wavelengths_nm: Option<Vec<f64>>,
    ) -> PyResult<(Flat<'py, f64>, Flat<'py, f64>)> {
        use skysvd::scattering::Scratch;
        let [h, sun, az, el, d] = equal_length(
            [
                &altitude_m,
                &sun_elevation_deg,
                &view_azimuth_deg,
                &view_elevation_deg,
                &distance_m,
            ],
            [
                "altitude_m",
                "sun_elevation_deg",
                "view_azimuth_deg",
                "view_elevation_deg",
                "distance_m",
            ],
        )?;
        let views = self.views(&h, &sun, &az, &el)?;
        if let Some(k) = d.iter().position(|d| d.is_nan() || *d < 0.0) {
            return Err(value_error(format!(
                "query {k}: distance {} m must be a number >= 0",
                d[k]
            )));
        }
        let (inscatter, transmittance) = py
            .detach(|| {
                self.with_channels(wavelengths_nm.as_deref(), |engine, channels| {
                    let segments = views
                        .par_iter()
                        .zip(&d)
                        .map_init(Scratch::default, |scratch, (view, d)| {
                            engine.spectral_segment(view, *d, scratch)
                        })
                        .collect::<skysvd::Result<Vec<_>>>()?;
                    let inscatter = channels.flatten(segments.iter().map(|s| &s.0[..]), |s| {
                        engine.colour(s).linear_srgb
                    });
                    let transmittance = channels.flatten(segments.iter().map(|s| &s.1[..]), |t| {
                        engine.rgb_transmittance(t)
                    });
                    Ok((inscatter, transmittance))
                })
            })
            .map_err(py_err)?;
        Ok((
            PyArray1::from_vec(py, inscatter),
            PyArray1::from_vec(py, transmittance),
        ))
    }
}

/// The channels of a reference answer: linear sRGB, or the values at requested wavelengths
/// (their indices in the solve of an engine at exactly those).
enum Channels {
    Rgb,
    Wavelengths(Vec<usize>),
}

impl Channels {
    /// Spectra (one per query) as the answer's channels, flattened; `rgb` is the linear-sRGB
    /// rule of the spectra's quantity (colour matching for radiance, the solar-weighted
    /// channel rule for transmittance).
    fn flatten<'a>(
        &self,
        spectra: impl Iterator<Item = &'a [f64]>,
        rgb: impl Fn(&[f64]) -> [f64; 3],
    ) -> Vec<f64> {
        match self {
            Channels::Rgb => spectra.flat_map(rgb).collect(),
            Channels::Wavelengths(index) => spectra
                .flat_map(|s| index.iter().map(move |&i| s[i]))
                .collect(),
        }
    }
}

impl Reference {
    /// The views of n queries (degrees in), each checked before the (slower) solve or
    /// integration, as the CLI does.
    fn views(
        &self,
        h: &[f64],
        sun: &[f64],
        az: &[f64],
        el: &[f64],
    ) -> PyResult<Vec<skysvd::sky::View>> {
        let views: Vec<skysvd::sky::View> = (0..h.len())
            .map(|k| skysvd::sky::View {
                altitude_m: h[k],
                sun_elevation_rad: sun[k].to_radians(),
                view_azimuth_rad: az[k].to_radians(),
                view_elevation_rad: el[k].to_radians(),
            })
            .collect();
        for (k, v) in views.iter().enumerate() {
            v.validate()
                .map_err(|e| value_error(format!("query {k}: {e}")))?;
        }
        Ok(views)
    }

    /// `answer(engine, channels)` with the engine at the atmosphere's wavelengths and linear
    /// sRGB channels, or with one solved at exactly `wavelengths_nm` (as
    /// `skysvd query --wavelengths` does) and those wavelengths as channels.
    fn with_channels<T>(
        &self,
        wavelengths_nm: Option<&[f64]>,
        answer: impl FnOnce(&SkyEngine, &Channels) -> skysvd::Result<T>,
    ) -> skysvd::Result<T> {
        match wavelengths_nm {
            None => answer(&self.engine, &Channels::Rgb),
            Some(w) => {
                let (engine, index) = self.spectral_engine(w)?;
                answer(&engine, &Channels::Wavelengths(index))
            }
        }
    }

    /// Spectra from `spectra(engine)` (one per query, at the engine's wavelengths) as the
    /// answer's channels ([`Self::with_channels`]), flattened.
    fn with_engine(
        &self,
        wavelengths_nm: Option<&[f64]>,
        spectra: impl Fn(&SkyEngine) -> skysvd::Result<Vec<Vec<f64>>>,
    ) -> skysvd::Result<Vec<f64>> {
        self.with_channels(wavelengths_nm, |engine, channels| {
            let spectra = spectra(engine)?;
            Ok(channels.flatten(spectra.iter().map(|s| &s[..]), |s| {
                engine.colour(s).linear_srgb
            }))
        })
    }
}

#[pymodule]
mod _skysvd {
    #[pymodule_export]
    use super::{
        bake, compress, display_code, exposure_from_ev100, sh9_irradiance, FormatError, Model,
        Reference, Table,
    };

    #[pymodule_init]
    fn init(m: &pyo3::Bound<'_, pyo3::types::PyModule>) -> pyo3::PyResult<()> {
        use pyo3::types::PyModuleMethods;
        m.add(
            "PRESETS",
            skysvd::atmosphere::PRESETS
                .iter()
                .map(|s| s.to_string())
                .collect::<Vec<_>>(),
        )?;
        m.add("PAPER_MODEL_BYTES", skysvd::compress::PAPER_MODEL_BYTES)?;
        m.add(
            "AERIAL_MODEL_BYTES",
            skysvd::aerial_compress::AERIAL_MODEL_BYTES,
        )?;
        let grid = skysvd::aerial::AerialAxes::earth();
        m.add(
            "DEFAULT_AERIAL_GRID",
            (
                grid.azimuth_count,
                grid.elevation_count,
                grid.distance_count,
            ),
        )?;
        m.add("EXPOSURE_PERCENTILE", skysvd::display::EXPOSURE_PERCENTILE)?;
        m.add(
            "LUMINOUS_EFFICACY_LM_PER_W",
            skysvd::display::LUMINOUS_EFFICACY_LM_PER_W,
        )?;
        m.add(
            "SRGB_LUMINANCE_WEIGHTS",
            skysvd::display::SRGB_LUMINANCE_WEIGHTS.to_vec(),
        )?;
        Ok(())
    }
}
