//! C API of the skysvd runtime: `libskysvd` (cdylib and staticlib) declared by
//! `include/skysvd.h`. Every function is a thin wrapper over [`skysvd_runtime`]; no rule of
//! the sky is computed here.
//!
//! Conventions (docs/conventions.md): radians and metres; relative view azimuth = view
//! bearing − sun bearing (0 toward the sun); bearings clockwise from north (north 0, east π/2);
//! world frame x east, y north, z up; radiance in linear sRGB W·m⁻²·sr⁻¹.
//!
//! Boundary rules: every entry point catches panics (`catch_unwind`) so none unwinds into C;
//! NULL pointers, misaligned pointers and too-small buffers are reported as errors, never
//! dereferenced. Fallible functions return 0 ([`SKYSVD_OK`]) or one of the `SKYSVD_ERROR_*`
//! codes and leave a message on the calling thread ([`skysvd_last_error`]). Non-finite inputs
//! follow the runtime: altitude and sun elevation clamp to the model's axes (NaN → the axis
//! minimum), a non-finite view direction or sun bearing of a query counts as 0, a non-finite
//! normal gives zero irradiance; a NaN or negative segment distance is the eye (0 m) and one
//! of at least the view ray's length (+∞ included) the whole ray; no output is ever NaN. A model
//! handle is immutable: one may be shared by any number of threads. An aerial volume is
//! written only by its update: lookups on one volume may run on any number of threads at once.
//!
//! The C type names (`skysvd_model`, `skysvd_model_info_t`, …) are kept in Rust so that the
//! header and this file read alike.
#![allow(non_camel_case_types)]

use skysvd_runtime::aerial::AerialVolume;
use skysvd_runtime::display::EXPOSURE_PERCENTILE;
use skysvd_runtime::display::{display_code, exposure_from_ev100, sky_percentile};
use skysvd_runtime::lighting::sh9_irradiance;
use skysvd_runtime::render::{
    render_display_into, Camera, DisplayCurve, Kernel, Projection, Scene,
};
use skysvd_runtime::{Error, SkyMap, SkyModel};
use std::cell::RefCell;
use std::ffi::{c_char, c_int, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::OnceLock;

/// Success.
pub const SKYSVD_OK: c_int = 0;
/// A required pointer argument was NULL.
pub const SKYSVD_ERROR_NULL: c_int = 1;
/// An argument is outside its domain (camera, projection, exposure, misaligned pointer, …).
pub const SKYSVD_ERROR_INVALID: c_int = 2;
/// A file could not be read.
pub const SKYSVD_ERROR_IO: c_int = 3;
/// Bytes that are not a valid model (wrong magic, truncated, corrupt, inconsistent header).
pub const SKYSVD_ERROR_FORMAT: c_int = 4;
/// An output buffer is shorter than the result.
pub const SKYSVD_ERROR_BUFFER_TOO_SMALL: c_int = 5;
/// An internal error (a Rust panic) was caught at the boundary: a bug, please report it.
pub const SKYSVD_ERROR_PANIC: c_int = 6;
/// The model carries no aerial perspective (baked with `--no-aerial`, or compressed without it).
pub const SKYSVD_ERROR_NO_AERIAL: c_int = 7;

/// `skysvd_camera_t.projection`: perspective, horizontal field of view.
pub const SKYSVD_PROJECTION_PERSPECTIVE: i32 = 0;
/// Equidistant fisheye, field of view across the image's shorter side.
pub const SKYSVD_PROJECTION_FISHEYE: i32 = 1;
/// Equirectangular, the whole sphere (field of view ignored).
pub const SKYSVD_PROJECTION_EQUIRECT: i32 = 2;

/// A loaded model (opaque to C). Immutable once loaded, so `&skysvd_model` is shared freely
/// between threads (`SkyModel` is `Sync`).
pub struct skysvd_model {
    model: SkyModel,
}

/// What [`skysvd_model_info`] reports: the model's axes and sun disc.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct skysvd_model_info_t {
    /// SVD terms L of I ≈ Σ_k s_k t_k, over all column groups (format version 2).
    pub terms: usize,
    pub altitude_count: usize,
    pub altitude_min_m: f64,
    pub altitude_max_m: f64,
    pub sun_elevation_count: usize,
    pub sun_elevation_min_rad: f64,
    pub sun_elevation_max_rad: f64,
    /// Sky-map columns (relative azimuth 0…π).
    pub azimuth_count: usize,
    /// Sky-map rows (elevation −π/2…π/2, the horizon between the two middle rows).
    pub elevation_count: usize,
    pub bottom_radius_m: f64,
    pub top_radius_m: f64,
    pub sun_angular_radius_rad: f64,
    pub limb_darkening_u: f64,
    /// Solar irradiance at the top of the atmosphere, linear sRGB W·m⁻².
    pub toa_irradiance_rgb: [f64; 3],
    /// SVD terms of the aerial perspective; 0 (and the three counts 0) if the model has none.
    pub aerial_terms: usize,
    /// Aerial-perspective directions: relative azimuths 0…π, elevations −π/2…π/2.
    pub aerial_azimuth_count: usize,
    pub aerial_elevation_count: usize,
    /// Distance nodes along each view ray, the eye and the ray's end included.
    pub aerial_distance_count: usize,
}

/// A camera of [`skysvd_render_display`] (the runtime's `render::Camera`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct skysvd_camera_t {
    /// Bearing of the view centre, clockwise from north.
    pub yaw_rad: f64,
    /// Elevation of the view centre, −π/2…π/2.
    pub pitch_rad: f64,
    /// Field of view (see the projections), (0, 2π); perspective below π.
    pub fov_rad: f64,
    /// One of `SKYSVD_PROJECTION_*`.
    pub projection: i32,
    /// Pixels, 1..=16384 each.
    pub width: u32,
    pub height: u32,
}

/// Viewpoint and sun of [`skysvd_render_display`].
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct skysvd_scene_t {
    pub altitude_m: f64,
    pub sun_elevation_rad: f64,
    /// Bearing of the sun, clockwise from north (must be finite).
    pub sun_azimuth_rad: f64,
    /// Non-zero draws the limb-darkened sun disc.
    pub draw_sun: i32,
}

/// A failure: its code and what was wrong.
struct Failure {
    code: c_int,
    message: String,
}

impl Failure {
    fn new(code: c_int, message: impl Into<String>) -> Self {
        Failure {
            code,
            message: message.into(),
        }
    }
    fn null(what: &str) -> Self {
        Failure::new(SKYSVD_ERROR_NULL, format!("{what} is NULL"))
    }
    fn invalid(message: impl Into<String>) -> Self {
        Failure::new(SKYSVD_ERROR_INVALID, message)
    }
    fn no_aerial() -> Self {
        Failure::new(
            SKYSVD_ERROR_NO_AERIAL,
            "the model has no aerial perspective (bake without --no-aerial and compress again)",
        )
    }
}

impl From<Error> for Failure {
    fn from(e: Error) -> Self {
        let code = match e {
            Error::Io { .. } => SKYSVD_ERROR_IO,
            Error::Format { .. } => SKYSVD_ERROR_FORMAT,
            Error::Config { .. } | Error::InvalidInput { .. } | Error::Other(_) => {
                SKYSVD_ERROR_INVALID
            }
        };
        Failure::new(code, e.to_string())
    }
}

type Outcome<T> = Result<T, Failure>;

thread_local! {
    /// This thread's last failure: code and message (C string).
    static LAST_ERROR: RefCell<(c_int, CString)> = RefCell::new((SKYSVD_OK, CString::default()));
}

fn record(function: &str, failure: Failure) -> c_int {
    let text = format!("{function}: {}", failure.message).replace('\0', "\\0");
    let message = CString::new(text).unwrap_or_default();
    // A thread being torn down has no slot left: the code is still returned.
    let _ = LAST_ERROR.try_with(|e| *e.borrow_mut() = (failure.code, message));
    failure.code
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".to_string()
    }
}

/// Runs `body` with panics caught: the status code of an `int`-returning entry point.
fn call(function: &str, body: impl FnOnce() -> Outcome<()>) -> c_int {
    match catch_unwind(AssertUnwindSafe(body)) {
        Ok(Ok(())) => SKYSVD_OK,
        Ok(Err(failure)) => record(function, failure),
        Err(payload) => record(
            function,
            Failure::new(
                SKYSVD_ERROR_PANIC,
                format!("internal error: {}", panic_message(&*payload)),
            ),
        ),
    }
}

/// As [`call`], for the constructors of handles: the new handle, or NULL with the failure
/// recorded.
fn call_handle<T>(function: &str, body: impl FnOnce() -> Outcome<T>) -> *mut T {
    let mut handle = std::ptr::null_mut();
    call(function, || {
        handle = Box::into_raw(Box::new(body()?));
        Ok(())
    });
    handle
}

/// [`call_handle`] for the loaders.
fn call_load(function: &str, body: impl FnOnce() -> Outcome<SkyModel>) -> *mut skysvd_model {
    call_handle(function, || Ok(skysvd_model { model: body()? }))
}

/// The model behind a handle, or a NULL failure.
///
/// # Safety
/// `m` is NULL or a handle from a loader that has not been freed.
unsafe fn model_ref<'a>(m: *const skysvd_model) -> Outcome<&'a SkyModel> {
    m.as_ref()
        .map(|h| &h.model)
        .ok_or_else(|| Failure::null("model"))
}

/// The model behind a handle if it carries an aerial perspective; a NULL or
/// [`SKYSVD_ERROR_NO_AERIAL`] failure otherwise.
///
/// # Safety
/// As [`model_ref`].
unsafe fn aerial_model_ref<'a>(m: *const skysvd_model) -> Outcome<&'a SkyModel> {
    let model = model_ref(m)?;
    if model.aerial.is_none() {
        return Err(Failure::no_aerial());
    }
    Ok(model)
}

/// 3n floats for n queries, or an INVALID failure when 3n floats cannot describe memory
/// (checked before any slice is made of n values).
fn rgb_floats(n: usize, what: &str) -> Outcome<usize> {
    n.checked_mul(3)
        .filter(|k| k.saturating_mul(4) <= isize::MAX as usize)
        .ok_or_else(|| Failure::invalid(format!("n = {n} {what} overflow 3n floats")))
}

/// `len` values at `p`, checked for NULL and alignment (an empty slice may be NULL).
///
/// # Safety
/// A non-NULL `p` points to at least `len` readable values of `T`.
unsafe fn input<'a, T>(p: *const T, len: usize, what: &str) -> Outcome<&'a [T]> {
    if len == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err(Failure::null(what));
    }
    if !p.is_aligned() {
        return Err(Failure::invalid(format!(
            "{what} is not aligned for its type"
        )));
    }
    fits_in_memory::<T>(len, what)?;
    Ok(std::slice::from_raw_parts(p, len))
}

/// A slice may span at most `isize::MAX` bytes: a larger count cannot describe real memory.
fn fits_in_memory<T>(len: usize, what: &str) -> Outcome<()> {
    match len.checked_mul(std::mem::size_of::<T>()) {
        Some(bytes) if bytes <= isize::MAX as usize => Ok(()),
        _ => Err(Failure::invalid(format!(
            "{what}: {len} values do not fit in memory"
        ))),
    }
}

/// The first `need` of the `len` values at `p`, checked for NULL, alignment and length.
///
/// # Safety
/// A non-NULL `p` points to at least `len` writable values of `T`.
unsafe fn output<'a, T>(p: *mut T, len: usize, need: usize, what: &str) -> Outcome<&'a mut [T]> {
    if p.is_null() {
        return Err(Failure::null(what));
    }
    if !p.is_aligned() {
        return Err(Failure::invalid(format!(
            "{what} is not aligned for its type"
        )));
    }
    if len < need {
        return Err(Failure::new(
            SKYSVD_ERROR_BUFFER_TOO_SMALL,
            format!("{what} holds {len} values, {need} are needed"),
        ));
    }
    fits_in_memory::<T>(need, what)?;
    Ok(std::slice::from_raw_parts_mut(p, need))
}

/// A fixed-size output (`float out_rgb[3]`, `float out[27]`, `double *out`): C cannot say its
/// length, so only NULL and alignment are checked.
///
/// # Safety
/// A non-NULL `p` points to `N` writable values of `T`.
unsafe fn fixed_output<'a, T, const N: usize>(p: *mut T, what: &str) -> Outcome<&'a mut [T]> {
    output(p, N, N, what)
}

/// Three doubles of a normal, checked.
///
/// # Safety
/// A non-NULL `p` points to 3 readable doubles.
unsafe fn normal3(p: *const f64) -> Outcome<[f64; 3]> {
    let n = input(p, 3, "normal")?;
    Ok([n[0], n[1], n[2]])
}

fn write_rgb(out: &mut [f32], rgb: [f32; 3]) {
    out.copy_from_slice(&rgb);
}

/// The crate version, e.g. "0.1.0" (static storage, never NULL).
#[no_mangle]
pub extern "C" fn skysvd_version() -> *const c_char {
    concat!(env!("CARGO_PKG_VERSION"), "\0").as_ptr().cast()
}

/// This thread's last failure message, "function: what was wrong" ("" if none); valid until
/// the next failing call on this thread. Successful calls leave it as it is.
#[no_mangle]
pub extern "C" fn skysvd_last_error() -> *const c_char {
    static EMPTY: &CStr = c"";
    catch_unwind(|| {
        LAST_ERROR
            .try_with(|e| e.borrow().1.as_ptr())
            .unwrap_or(EMPTY.as_ptr())
    })
    .unwrap_or(EMPTY.as_ptr())
}

/// This thread's last failure code (`SKYSVD_OK` if none): the code behind a NULL from a loader.
#[no_mangle]
pub extern "C" fn skysvd_last_error_code() -> c_int {
    catch_unwind(|| LAST_ERROR.try_with(|e| e.borrow().0).unwrap_or(SKYSVD_OK))
        .unwrap_or(SKYSVD_ERROR_PANIC)
}

/// Loads a `.skysvd` file (`SkyModel::load`); NULL on failure (see `skysvd_last_error`).
///
/// # Safety
/// `path` is NULL or a NUL-terminated string.
#[no_mangle]
pub unsafe extern "C" fn skysvd_model_load(path: *const c_char) -> *mut skysvd_model {
    call_load("skysvd_model_load", || {
        if path.is_null() {
            return Err(Failure::null("path"));
        }
        let bytes = CStr::from_ptr(path).to_bytes();
        #[cfg(unix)]
        let path = std::path::Path::new(
            <std::ffi::OsStr as std::os::unix::ffi::OsStrExt>::from_bytes(bytes),
        );
        #[cfg(not(unix))]
        let path = std::path::Path::new(
            std::str::from_utf8(bytes).map_err(|_| Failure::invalid("path is not UTF-8"))?,
        );
        Ok(SkyModel::load(path)?)
    })
}

/// Reads a model from `len` bytes of a `.skysvd` file held in memory (copied: the caller may
/// free them afterwards); NULL on failure.
///
/// # Safety
/// `bytes` is NULL or points to `len` readable bytes.
#[no_mangle]
pub unsafe extern "C" fn skysvd_model_load_bytes(
    bytes: *const u8,
    len: usize,
) -> *mut skysvd_model {
    call_load("skysvd_model_load_bytes", || {
        if bytes.is_null() {
            return Err(Failure::null("bytes"));
        }
        fits_in_memory::<u8>(len, "bytes")?;
        let data = std::slice::from_raw_parts(bytes, len).to_vec();
        Ok(SkyModel::from_bytes("bytes", data)?)
    })
}

/// Frees a model (NULL is ignored). The handle must not be used afterwards, nor freed twice.
///
/// # Safety
/// `model` is NULL or a live handle from a loader, used by no other thread during the call.
#[no_mangle]
pub unsafe extern "C" fn skysvd_model_free(model: *mut skysvd_model) {
    if !model.is_null() {
        // Dropping plain vectors cannot panic; the guard keeps the rule without exception.
        let _ = catch_unwind(AssertUnwindSafe(|| drop(Box::from_raw(model))));
    }
}

/// Fills `out` with the model's axes and sun disc.
///
/// # Safety
/// `m` is NULL or a live handle; `out` is NULL or points to a writable `skysvd_model_info_t`.
#[no_mangle]
pub unsafe extern "C" fn skysvd_model_info(
    m: *const skysvd_model,
    out: *mut skysvd_model_info_t,
) -> c_int {
    call("skysvd_model_info", || {
        let model = model_ref(m)?;
        let out = &mut fixed_output::<_, 1>(out, "out")?[0];
        let a = &model.axes;
        *out = skysvd_model_info_t {
            terms: model.terms(),
            altitude_count: a.altitude_count,
            altitude_min_m: a.altitude_min_m,
            altitude_max_m: a.altitude_max_m,
            sun_elevation_count: a.sun_elevation_count,
            sun_elevation_min_rad: a.sun_elevation_min_rad,
            sun_elevation_max_rad: a.sun_elevation_max_rad,
            azimuth_count: a.azimuth_count,
            elevation_count: a.elevation_count,
            bottom_radius_m: a.bottom_radius_m,
            top_radius_m: model.top_radius_m,
            sun_angular_radius_rad: model.sun.angular_radius_rad,
            limb_darkening_u: model.sun.limb_darkening_u,
            toa_irradiance_rgb: model.toa_irradiance_rgb,
            ..Default::default()
        };
        if let Some(aerial) = &model.aerial {
            out.aerial_terms = aerial.terms;
            out.aerial_azimuth_count = aerial.axes.azimuth_count;
            out.aerial_elevation_count = aerial.axes.elevation_count;
            out.aerial_distance_count = aerial.axes.distance_count;
        }
        Ok(())
    })
}

/// The conditions the model shows (`SkyModel::conditions`): visibility km, total ozone DU,
/// ground albedo, each NaN where the model's atmosphere does not define it; for a model family
/// the selected ones, and in `out_axes` (may be NULL) the number of condition axes it varies
/// (0: one atmosphere).
///
/// # Safety
/// `m` is NULL or a live handle; `out_conditions` is NULL or points to 3 writable doubles;
/// `out_axes` is NULL or points to a writable size_t.
#[no_mangle]
pub unsafe extern "C" fn skysvd_model_conditions(
    m: *const skysvd_model,
    out_conditions: *mut f64,
    out_axes: *mut usize,
) -> c_int {
    call("skysvd_model_conditions", || {
        let model = model_ref(m)?;
        let out = fixed_output::<_, 3>(out_conditions, "out_conditions")?;
        for (o, v) in out.iter_mut().zip(model.conditions.values()) {
            *o = v.unwrap_or(f64::NAN);
        }
        if let Some(axes) = out_axes.as_mut() {
            *axes = model.condition_grid.axes.len();
        }
        Ok(())
    })
}

/// Selects the conditions a model family shows (`SkyModel::set_conditions`): visibility km,
/// total ozone DU, ground albedo, each NaN to keep the current value; values clamp to the
/// family's axes. A condition the model does not vary (every one, for a model of one
/// atmosphere) must be NaN or the model's own: otherwise SKYSVD_ERROR_INVALID, the model
/// unchanged. Not while another thread uses the handle.
///
/// # Safety
/// `m` is NULL or a live handle used by no other thread during the call.
#[no_mangle]
pub unsafe extern "C" fn skysvd_model_set_conditions(
    m: *mut skysvd_model,
    visibility_km: f64,
    ozone_du: f64,
    ground_albedo: f64,
) -> c_int {
    call("skysvd_model_set_conditions", || {
        let handle = m.as_mut().ok_or_else(|| Failure::null("model"))?;
        let request = skysvd_runtime::conditions::Conditions::from_values(
            [visibility_km, ozone_du, ground_albedo].map(|v| (!v.is_nan()).then_some(v)),
        );
        handle
            .model
            .set_conditions(&request)
            .map_err(|e| Failure::invalid(e.to_string()))
    })
}

/// Reconstructs the sky map (`SkyModel::sky_map`: I = row_scale · column_scale · f(Σ_k s_k t_k))
/// into `out_rgb`, layout `[row][column][rgb]`, rows = elevation_count, columns =
/// azimuth_count; `out_len` counts floats and must be ≥ rows · columns · 3.
///
/// # Safety
/// `m` is NULL or a live handle; `out_rgb` is NULL or points to `out_len` writable floats.
#[no_mangle]
pub unsafe extern "C" fn skysvd_sky_map(
    m: *const skysvd_model,
    altitude_m: f64,
    sun_elevation_rad: f64,
    out_rgb: *mut f32,
    out_len: usize,
) -> c_int {
    call("skysvd_sky_map", || {
        let model = model_ref(m)?;
        let need = model.axes.directions() * 3;
        let out = output(out_rgb, out_len, need, "out_rgb")?;
        out.copy_from_slice(&model.sky_map(altitude_m, sun_elevation_rad).values);
        Ok(())
    })
}

/// The direction of sky-map texel (`row`, `column`) seen from `altitude_m`: relative azimuth
/// (0…π) and elevation, rad (`TableAxes::azimuth_rad`, `elevation_rad`).
///
/// # Safety
/// `m` is NULL or a live handle; each output is NULL or points to a writable double.
#[no_mangle]
pub unsafe extern "C" fn skysvd_texel_direction(
    m: *const skysvd_model,
    altitude_m: f64,
    row: usize,
    column: usize,
    out_relative_azimuth_rad: *mut f64,
    out_elevation_rad: *mut f64,
) -> c_int {
    call("skysvd_texel_direction", || {
        let model = model_ref(m)?;
        let a = &model.axes;
        if row >= a.elevation_count || column >= a.azimuth_count {
            return Err(Failure::invalid(format!(
                "texel ({row}, {column}) is outside the {}x{} map (rows x columns)",
                a.elevation_count, a.azimuth_count
            )));
        }
        let az = fixed_output::<_, 1>(out_relative_azimuth_rad, "out_relative_azimuth_rad")?;
        let el = fixed_output::<_, 1>(out_elevation_rad, "out_elevation_rad")?;
        az[0] = a.azimuth_rad(column);
        el[0] = a.elevation_rad(row, skysvd_runtime::axes::clamp_altitude(a, altitude_m));
        Ok(())
    })
}

/// Sky radiance (linear sRGB W·m⁻²·sr⁻¹) in one direction: view azimuth relative to the sun
/// and elevation, rad (`SkyModel::radiance`; reconstructs a sky map per call: use
/// `skysvd_radiance_many` for many directions).
///
/// # Safety
/// `m` is NULL or a live handle; `out_rgb` is NULL or points to 3 writable floats.
#[no_mangle]
pub unsafe extern "C" fn skysvd_radiance(
    m: *const skysvd_model,
    altitude_m: f64,
    sun_elevation_rad: f64,
    view_azimuth_rad: f64,
    view_elevation_rad: f64,
    out_rgb: *mut f32,
) -> c_int {
    call("skysvd_radiance", || {
        let model = model_ref(m)?;
        let out = fixed_output::<_, 3>(out_rgb, "out_rgb")?;
        write_rgb(
            out,
            model.radiance(
                altitude_m,
                sun_elevation_rad,
                view_azimuth_rad,
                view_elevation_rad,
            ),
        );
        Ok(())
    })
}

/// Sky radiance in `n` directions from one reconstruction: `view_azimuth_rad[i]` (relative to
/// the sun) and `view_elevation_rad[i]` → `out_rgb[3i..3i+3]`; `out_len` counts floats,
/// ≥ 3n. With n = 0 the pointers may be NULL.
///
/// # Safety
/// `m` is NULL or a live handle; the direction arrays are NULL or hold `n` doubles; `out_rgb`
/// is NULL or points to `out_len` writable floats.
#[no_mangle]
pub unsafe extern "C" fn skysvd_radiance_many(
    m: *const skysvd_model,
    altitude_m: f64,
    sun_elevation_rad: f64,
    view_azimuth_rad: *const f64,
    view_elevation_rad: *const f64,
    n: usize,
    out_rgb: *mut f32,
    out_len: usize,
) -> c_int {
    call("skysvd_radiance_many", || {
        let model = model_ref(m)?;
        let need = rgb_floats(n, "directions")?;
        let azimuths = input(view_azimuth_rad, n, "view_azimuth_rad")?;
        let elevations = input(view_elevation_rad, n, "view_elevation_rad")?;
        if need == 0 {
            return Ok(());
        }
        let out = output(out_rgb, out_len, need, "out_rgb")?;
        let map = model.sky_map(altitude_m, sun_elevation_rad);
        for ((rgb, az), el) in out.chunks_exact_mut(3).zip(azimuths).zip(elevations) {
            write_rgb(rgb, map.radiance(*az, *el));
        }
        Ok(())
    })
}

/// Signature shared by the three sun queries of the runtime.
type SunQuery = fn(&SkyModel, f64, f64) -> [f32; 3];

/// # Safety
/// As the public sun queries.
unsafe fn sun_query(
    function: &str,
    query: SunQuery,
    m: *const skysvd_model,
    altitude_m: f64,
    sun_elevation_rad: f64,
    out_rgb: *mut f32,
) -> c_int {
    call(function, || {
        let model = model_ref(m)?;
        let out = fixed_output::<_, 3>(out_rgb, "out_rgb")?;
        write_rgb(out, query(model, altitude_m, sun_elevation_rad));
        Ok(())
    })
}

/// Radiance at the centre of the sun's disc, linear sRGB W·m⁻²·sr⁻¹:
/// L₀ = T · E_toa / (π ρ² (1 − u/3)); toward the limb multiply by 1 − u(1 − cos α')
/// (`SkyModel::sun_radiance`).
///
/// # Safety
/// `m` is NULL or a live handle; `out_rgb` is NULL or points to 3 writable floats.
#[no_mangle]
pub unsafe extern "C" fn skysvd_sun_radiance(
    m: *const skysvd_model,
    altitude_m: f64,
    sun_elevation_rad: f64,
    out_rgb: *mut f32,
) -> c_int {
    sun_query(
        "skysvd_sun_radiance",
        SkyModel::sun_radiance,
        m,
        altitude_m,
        sun_elevation_rad,
        out_rgb,
    )
}

/// Solar irradiance on a surface facing the sun, linear sRGB W·m⁻²: E = T · E_toa
/// (`SkyModel::sun_irradiance`; on a surface of normal n multiply by max(0, n·s)).
///
/// # Safety
/// `m` is NULL or a live handle; `out_rgb` is NULL or points to 3 writable floats.
#[no_mangle]
pub unsafe extern "C" fn skysvd_sun_irradiance(
    m: *const skysvd_model,
    altitude_m: f64,
    sun_elevation_rad: f64,
    out_rgb: *mut f32,
) -> c_int {
    sun_query(
        "skysvd_sun_irradiance",
        SkyModel::sun_irradiance,
        m,
        altitude_m,
        sun_elevation_rad,
        out_rgb,
    )
}

/// Transmittance T from the viewpoint to the sun per channel, 0…1
/// (`SkyModel::sun_transmittance`).
///
/// # Safety
/// `m` is NULL or a live handle; `out_rgb` is NULL or points to 3 writable floats.
#[no_mangle]
pub unsafe extern "C" fn skysvd_sun_transmittance(
    m: *const skysvd_model,
    altitude_m: f64,
    sun_elevation_rad: f64,
    out_rgb: *mut f32,
) -> c_int {
    sun_query(
        "skysvd_sun_transmittance",
        SkyModel::sun_transmittance,
        m,
        altitude_m,
        sun_elevation_rad,
        out_rgb,
    )
}

/// Sky irradiance (W·m⁻², sun disc excluded) on a surface of world normal `normal`
/// (x east, y north, z up; any length) for a sun at bearing `sun_azimuth_rad`:
/// E(n) = ∫ L(ω) max(0, n·ω) dω over the sphere (`SkyModel::irradiance`).
///
/// # Safety
/// `m` is NULL or a live handle; `normal` is NULL or holds 3 doubles; `out_rgb` is NULL or
/// points to 3 writable floats.
#[no_mangle]
pub unsafe extern "C" fn skysvd_irradiance(
    m: *const skysvd_model,
    altitude_m: f64,
    sun_elevation_rad: f64,
    sun_azimuth_rad: f64,
    normal: *const f64,
    out_rgb: *mut f32,
) -> c_int {
    call("skysvd_irradiance", || {
        let model = model_ref(m)?;
        let n = normal3(normal)?;
        let out = fixed_output::<_, 3>(out_rgb, "out_rgb")?;
        write_rgb(
            out,
            model.irradiance(altitude_m, sun_elevation_rad, sun_azimuth_rad, n),
        );
        Ok(())
    })
}

/// Order-2 SH coefficients of the sky's radiance in the world frame, L_lm = ∫ L Y_lm dω,
/// sun disc excluded (`SkyModel::sh9`): `out_rgb[3k + c]`, k = 0..8 in the order Y₀₀, Y₁₋₁,
/// Y₁₀, Y₁₁, Y₂₋₂, Y₂₋₁, Y₂₀, Y₂₁, Y₂₂.
///
/// # Safety
/// `m` is NULL or a live handle; `out_rgb` is NULL or points to 27 writable floats.
#[no_mangle]
pub unsafe extern "C" fn skysvd_sh9(
    m: *const skysvd_model,
    altitude_m: f64,
    sun_elevation_rad: f64,
    sun_azimuth_rad: f64,
    out_rgb: *mut f32,
) -> c_int {
    call("skysvd_sh9", || {
        let model = model_ref(m)?;
        let out = fixed_output::<_, 27>(out_rgb, "out_rgb")?;
        let sh = model.sh9(altitude_m, sun_elevation_rad, sun_azimuth_rad);
        out.copy_from_slice(sh.as_flattened());
        Ok(())
    })
}

/// Irradiance (W·m⁻²) on a surface of world normal `normal` from SH coefficients `sh_rgb`
/// (as `skysvd_sh9` writes them): E(n) = Σ Â_l L_lm Y_lm(n), Â = π, 2π/3, π/4
/// (`lighting::sh9_irradiance`).
///
/// # Safety
/// `sh_rgb` is NULL or holds 27 floats; `normal` is NULL or holds 3 doubles; `out_rgb` is NULL
/// or points to 3 writable floats.
#[no_mangle]
pub unsafe extern "C" fn skysvd_sh9_irradiance(
    sh_rgb: *const f32,
    normal: *const f64,
    out_rgb: *mut f32,
) -> c_int {
    call("skysvd_sh9_irradiance", || {
        let sh = input(sh_rgb, 27, "sh_rgb")?;
        let n = normal3(normal)?;
        let out = fixed_output::<_, 3>(out_rgb, "out_rgb")?;
        let mut coefficients = [[0.0f32; 3]; 9];
        coefficients.as_flattened_mut().copy_from_slice(sh);
        write_rgb(out, sh9_irradiance(&coefficients, n));
        Ok(())
    })
}

/// The auto-exposure key L98 of the sky map at a viewpoint: the solid-angle-weighted 98th
/// percentile of Y = 0.2126729 r + 0.7151522 g + 0.0721750 b over the texels above the
/// geometric horizon, W·m⁻²·sr⁻¹ (`display::sky_percentile`); auto exposure = 1 / L98.
///
/// # Safety
/// `m` is NULL or a live handle; `out_l98` is NULL or points to a writable double.
#[no_mangle]
pub unsafe extern "C" fn skysvd_l98(
    m: *const skysvd_model,
    altitude_m: f64,
    sun_elevation_rad: f64,
    out_l98: *mut f64,
) -> c_int {
    call("skysvd_l98", || {
        let model = model_ref(m)?;
        let out = fixed_output::<_, 1>(out_l98, "out_l98")?;
        let map = model.sky_map(altitude_m, sun_elevation_rad);
        out[0] = l98(&map);
        Ok(())
    })
}

fn l98(map: &SkyMap) -> f64 {
    sky_percentile(
        &map.axes,
        map.altitude_m,
        &map.values,
        3,
        EXPOSURE_PERCENTILE,
    )
}

/// The 8-bit display code of an exposed linear value x = exposure · radiance:
/// round(255 · sRGB(1 − e⁻ˣ)), 0 for NaN or x ≤ 0 (`display::display_code`).
#[no_mangle]
pub extern "C" fn skysvd_display_code(x: f64) -> u8 {
    catch_unwind(|| display_code(x)).unwrap_or(0)
}

/// The exposure multiplier of a photographic EV100 for radiance in W·m⁻²·sr⁻¹:
/// 683 / (1.2 · 2^EV100) (`display::exposure_from_ev100`).
#[no_mangle]
pub extern "C" fn skysvd_exposure_from_ev100(ev100: f64) -> f64 {
    catch_unwind(|| exposure_from_ev100(ev100)).unwrap_or(f64::NAN)
}

/// A display frame (`render::render_display_into`): row-major 8-bit sRGB, 3 bytes a pixel,
/// codes round(255 · sRGB(1 − e^(−exposure_scale · radiance))), sky plus (if `draw_sun`) the
/// sun disc. `out_len` counts bytes, ≥ width · height · 3. `exposure_scale` must be positive
/// and finite (auto exposure: 1 / `skysvd_l98`; photographic: `skysvd_exposure_from_ev100`).
/// Pixels outside a fisheye circle are written as 0.
///
/// # Safety
/// `m` is NULL or a live handle; `camera` and `scene` are NULL or point to their structs;
/// `out_rgb8` is NULL or points to `out_len` writable bytes.
#[no_mangle]
pub unsafe extern "C" fn skysvd_render_display(
    m: *const skysvd_model,
    camera: *const skysvd_camera_t,
    scene: *const skysvd_scene_t,
    exposure_scale: f64,
    out_rgb8: *mut u8,
    out_len: usize,
) -> c_int {
    call("skysvd_render_display", || {
        let model = model_ref(m)?;
        let c = input(camera, 1, "camera")?[0];
        let s = input(scene, 1, "scene")?[0];
        let projection = match c.projection {
            SKYSVD_PROJECTION_PERSPECTIVE => Projection::Perspective,
            SKYSVD_PROJECTION_FISHEYE => Projection::Fisheye,
            SKYSVD_PROJECTION_EQUIRECT => Projection::Equirect,
            p => {
                return Err(Failure::invalid(format!(
                    "camera projection {p} (expected 0 perspective, 1 fisheye or 2 equirect)"
                )))
            }
        };
        let camera = Camera {
            yaw_rad: c.yaw_rad,
            pitch_rad: c.pitch_rad,
            fov_rad: c.fov_rad,
            projection,
            width: c.width as usize,
            height: c.height as usize,
        };
        camera.validate()?;
        if !s.sun_azimuth_rad.is_finite() {
            return Err(Failure::invalid(format!(
                "scene sun_azimuth_rad {} is not finite",
                s.sun_azimuth_rad
            )));
        }
        // The tone curve's gain is an f32 per pixel: bounded so that no product is NaN.
        if !(exposure_scale > 0.0 && (exposure_scale as f32).is_finite()) {
            return Err(Failure::invalid(format!(
                "exposure_scale {exposure_scale} must be finite and > 0 (1/L98 for auto exposure)"
            )));
        }
        let need = camera.width * camera.height * 3;
        let out = output(out_rgb8, out_len, need, "out_rgb8")?;
        let map = model.sky_map(s.altitude_m, s.sun_elevation_rad);
        let scene = Scene {
            sun_elevation_rad: s.sun_elevation_rad,
            sun_azimuth_rad: s.sun_azimuth_rad,
            sun_radiance: if s.draw_sun != 0 {
                model.sun_radiance(s.altitude_m, s.sun_elevation_rad)
            } else {
                [0.0; 3]
            },
            sun_disc: model.sun,
        };
        static CURVE: OnceLock<DisplayCurve> = OnceLock::new();
        let curve = CURVE.get_or_init(DisplayCurve::new);
        // Pixels the renderer leaves as they are (outside a fisheye circle) stay black.
        let mut frame = vec![[0u8; 3]; camera.width * camera.height];
        render_display_into(
            &map,
            &scene,
            &camera,
            exposure_scale,
            curve,
            Kernel::Auto,
            &mut frame,
        )?;
        out.copy_from_slice(frame.as_flattened());
        Ok(())
    })
}

// ---- Aerial perspective and surface light ----

/// One frame's aerial perspective (opaque to C): the sky map and the aerial volume of one
/// viewpoint and sun, reused for every pixel of the frame (`AerialVolume`, `SkyMap`).
pub struct skysvd_aerial_volume {
    map: SkyMap,
    volume: AerialVolume,
}

impl skysvd_aerial_volume {
    /// Reconstructs both for a viewpoint and sun into the handle's storage
    /// (`SkyModel::sky_map_into`, `aerial_volume_into`).
    fn update(&mut self, model: &SkyModel, altitude_m: f64, sun_elevation_rad: f64) {
        model.sky_map_into(altitude_m, sun_elevation_rad, &mut self.map);
        model.aerial_volume_into(altitude_m, sun_elevation_rad, &mut self.volume);
    }

    /// In-scatter and transmittance of one segment (`AerialVolume::aerial_perspective`).
    fn lookup(
        &self,
        azimuth_rad: f64,
        elevation_rad: f64,
        distance_m: f64,
    ) -> ([f32; 3], [f32; 3]) {
        let ap = self
            .volume
            .aerial_perspective(&self.map, azimuth_rad, elevation_rad, distance_m);
        (ap.inscatter, ap.transmittance)
    }
}

/// 1 if the model carries an aerial perspective (`skysvd_aerial_*` and `skysvd_surface_light`
/// work on it), 0 if not. A NULL model gives 0 and records `SKYSVD_ERROR_NULL`.
///
/// # Safety
/// `m` is NULL or a live handle.
#[no_mangle]
pub unsafe extern "C" fn skysvd_has_aerial(m: *const skysvd_model) -> c_int {
    let mut has = 0;
    call("skysvd_has_aerial", || {
        has = c_int::from(model_ref(m)?.aerial.is_some());
        Ok(())
    });
    has
}

/// In-scatter L_in (linear sRGB W·m⁻²·sr⁻¹) and transmittance T (0…1 per channel) of the first
/// `distance_m` metres of one view ray (relative azimuth and elevation, rad), so that a surface
/// of radiance L_s there is seen as L_s · T + L_in (`SkyModel::aerial_perspective`; reconstructs
/// a sky map and an aerial volume per call: use `skysvd_aerial_volume_*` for many pixels).
///
/// # Safety
/// `m` is NULL or a live handle; each output is NULL or points to 3 writable floats.
#[no_mangle]
pub unsafe extern "C" fn skysvd_aerial_perspective(
    m: *const skysvd_model,
    altitude_m: f64,
    sun_elevation_rad: f64,
    view_azimuth_rad: f64,
    view_elevation_rad: f64,
    distance_m: f64,
    out_inscatter: *mut f32,
    out_transmittance: *mut f32,
) -> c_int {
    call("skysvd_aerial_perspective", || {
        let model = aerial_model_ref(m)?;
        let inscatter = fixed_output::<_, 3>(out_inscatter, "out_inscatter")?;
        let transmittance = fixed_output::<_, 3>(out_transmittance, "out_transmittance")?;
        let ap = model.aerial_perspective(
            altitude_m,
            sun_elevation_rad,
            view_azimuth_rad,
            view_elevation_rad,
            distance_m,
        )?;
        write_rgb(inscatter, ap.inscatter);
        write_rgb(transmittance, ap.transmittance);
        Ok(())
    })
}

/// A new aerial volume for a viewpoint and sun; NULL on failure (NULL model, or
/// `SKYSVD_ERROR_NO_AERIAL`). Free with `skysvd_aerial_volume_free`.
///
/// # Safety
/// `m` is NULL or a live handle.
#[no_mangle]
pub unsafe extern "C" fn skysvd_aerial_volume_create(
    m: *const skysvd_model,
    altitude_m: f64,
    sun_elevation_rad: f64,
) -> *mut skysvd_aerial_volume {
    call_handle("skysvd_aerial_volume_create", || {
        let model = aerial_model_ref(m)?;
        let mut v = skysvd_aerial_volume {
            map: SkyMap::new(
                model.axes,
                model.top_radius_m,
                altitude_m,
                sun_elevation_rad,
                vec![],
            ),
            volume: AerialVolume::default(),
        };
        v.update(model, altitude_m, sun_elevation_rad);
        Ok(v)
    })
}

/// Rebuilds a volume for a new viewpoint and sun (once per frame), reusing its storage. On
/// failure the volume keeps its previous frame.
///
/// # Safety
/// `volume` is NULL or a live volume that no other thread uses during the call; `m` is NULL
/// or a live handle.
#[no_mangle]
pub unsafe extern "C" fn skysvd_aerial_volume_update(
    volume: *mut skysvd_aerial_volume,
    m: *const skysvd_model,
    altitude_m: f64,
    sun_elevation_rad: f64,
) -> c_int {
    call("skysvd_aerial_volume_update", || {
        let v = volume.as_mut().ok_or_else(|| Failure::null("volume"))?;
        let model = aerial_model_ref(m)?;
        v.update(model, altitude_m, sun_elevation_rad);
        Ok(())
    })
}

/// Frees a volume (NULL is ignored).
///
/// # Safety
/// `volume` is NULL or a live volume, used by no other thread during the call.
#[no_mangle]
pub unsafe extern "C" fn skysvd_aerial_volume_free(volume: *mut skysvd_aerial_volume) {
    if !volume.is_null() {
        let _ = catch_unwind(AssertUnwindSafe(|| drop(Box::from_raw(volume))));
    }
}

/// The volume behind a pointer, or a NULL failure.
///
/// # Safety
/// `v` is NULL or a live volume.
unsafe fn volume_ref<'a>(v: *const skysvd_aerial_volume) -> Outcome<&'a skysvd_aerial_volume> {
    v.as_ref().ok_or_else(|| Failure::null("volume"))
}

/// In-scatter and transmittance of one segment from a volume: view azimuth relative to the sun
/// and elevation (rad), distance (m). L_in = M (f ⊙ M⁻¹ L_sky), f the volume's fraction
/// (bilinear over directions, linear between distance nodes), T = exp(−τ); a distance of at
/// least the view ray's length gives the sky's radiance and the whole ray's transmittance.
///
/// # Safety
/// `volume` is NULL or a live volume; each output is NULL or points to 3 writable floats.
#[no_mangle]
pub unsafe extern "C" fn skysvd_aerial_volume_lookup(
    volume: *const skysvd_aerial_volume,
    view_azimuth_rad: f64,
    view_elevation_rad: f64,
    distance_m: f64,
    out_inscatter: *mut f32,
    out_transmittance: *mut f32,
) -> c_int {
    call("skysvd_aerial_volume_lookup", || {
        let v = volume_ref(volume)?;
        let inscatter = fixed_output::<_, 3>(out_inscatter, "out_inscatter")?;
        let transmittance = fixed_output::<_, 3>(out_transmittance, "out_transmittance")?;
        let (l, t) = v.lookup(view_azimuth_rad, view_elevation_rad, distance_m);
        write_rgb(inscatter, l);
        write_rgb(transmittance, t);
        Ok(())
    })
}

/// `n` segments from a volume: `view_azimuth_rad[i]`, `view_elevation_rad[i]`, `distance_m[i]`
/// → `out_inscatter[3i..3i+3]`, `out_transmittance[3i..3i+3]`; each length counts floats,
/// ≥ 3n. With n = 0 the pointers may be NULL.
///
/// # Safety
/// `volume` is NULL or a live volume; the input arrays are NULL or hold `n` doubles; each
/// output is NULL or points to its length of writable floats.
#[no_mangle]
pub unsafe extern "C" fn skysvd_aerial_volume_lookup_many(
    volume: *const skysvd_aerial_volume,
    view_azimuth_rad: *const f64,
    view_elevation_rad: *const f64,
    distance_m: *const f64,
    n: usize,
    out_inscatter: *mut f32,
    inscatter_len: usize,
    out_transmittance: *mut f32,
    transmittance_len: usize,
) -> c_int {
    call("skysvd_aerial_volume_lookup_many", || {
        let v = volume_ref(volume)?;
        let need = rgb_floats(n, "segments")?;
        let azimuths = input(view_azimuth_rad, n, "view_azimuth_rad")?;
        let elevations = input(view_elevation_rad, n, "view_elevation_rad")?;
        let distances = input(distance_m, n, "distance_m")?;
        if need == 0 {
            return Ok(());
        }
        let inscatter = output(out_inscatter, inscatter_len, need, "out_inscatter")?;
        let transmittance = output(
            out_transmittance,
            transmittance_len,
            need,
            "out_transmittance",
        )?;
        let segments = azimuths.iter().zip(elevations).zip(distances);
        for ((l, t), ((az, el), d)) in inscatter
            .chunks_exact_mut(3)
            .zip(transmittance.chunks_exact_mut(3))
            .zip(segments)
        {
            let (li, ti) = v.lookup(*az, *el, *d);
            write_rgb(l, li);
            write_rgb(t, ti);
        }
        Ok(())
    })
}

/// The light reaching a surface point at altitude `altitude_m` with the sun at
/// `sun_elevation_rad` above that point's horizon and bearing `sun_azimuth_rad`, for a world
/// normal (x east, y north, z up; any length): the sun's transmittance T and irradiance
/// E_sun = T · E_toa facing the sun (times max(0, n·s) on the surface), and the sky's
/// irradiance E_sky(n) from the model's order-2 SH at that altitude (`SkyModel::surface_light`,
/// `SurfaceLight::sky_irradiance`). No sky map is reconstructed (about 0.5 µs a point).
///
/// # Safety
/// `m` is NULL or a live handle; `normal` is NULL or holds 3 doubles; each output is NULL or
/// points to 3 writable floats.
#[no_mangle]
pub unsafe extern "C" fn skysvd_surface_light(
    m: *const skysvd_model,
    altitude_m: f64,
    sun_elevation_rad: f64,
    sun_azimuth_rad: f64,
    normal: *const f64,
    out_sun_transmittance: *mut f32,
    out_sun_irradiance: *mut f32,
    out_sky_irradiance: *mut f32,
) -> c_int {
    call("skysvd_surface_light", || {
        let model = aerial_model_ref(m)?;
        let n = normal3(normal)?;
        let sun_t = fixed_output::<_, 3>(out_sun_transmittance, "out_sun_transmittance")?;
        let sun_e = fixed_output::<_, 3>(out_sun_irradiance, "out_sun_irradiance")?;
        let sky_e = fixed_output::<_, 3>(out_sky_irradiance, "out_sky_irradiance")?;
        let light = model.surface_light(altitude_m, sun_elevation_rad)?;
        write_rgb(sun_t, light.sun_transmittance);
        write_rgb(sun_e, light.sun_irradiance);
        write_rgb(sky_e, light.sky_irradiance(n, sun_azimuth_rad));
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failures_name_the_function_and_keep_their_code() {
        let code = unsafe { skysvd_model_info(std::ptr::null(), std::ptr::null_mut()) };
        assert_eq!(code, SKYSVD_ERROR_NULL);
        assert_eq!(skysvd_last_error_code(), SKYSVD_ERROR_NULL);
        let text = unsafe { CStr::from_ptr(skysvd_last_error()) }
            .to_str()
            .unwrap();
        assert_eq!(text, "skysvd_model_info: model is NULL");
    }

    #[test]
    fn panics_become_error_codes() {
        let code = call("test", || panic!("boom {}", 7));
        assert_eq!(code, SKYSVD_ERROR_PANIC);
        let text = unsafe { CStr::from_ptr(skysvd_last_error()) }
            .to_str()
            .unwrap();
        assert_eq!(text, "test: internal error: boom 7");
    }

    #[test]
    fn messages_with_nul_bytes_survive() {
        call("test", || Err(Failure::invalid("a\0b")));
        let text = unsafe { CStr::from_ptr(skysvd_last_error()) }
            .to_str()
            .unwrap();
        assert_eq!(text, "test: a\\0b");
    }

    #[test]
    fn version_is_the_crate_version() {
        let v = unsafe { CStr::from_ptr(skysvd_version()) }
            .to_str()
            .unwrap();
        assert_eq!(v, env!("CARGO_PKG_VERSION"));
    }
}
