//! CPU rendering of a sky map through a camera: the paper's display step on the CPU.
//!
//! Angles follow [`crate::convention`]: world frame x east, y north, z up; bearings clockwise
//! from north. The sun sits at bearing `sun_azimuth_rad`; the sky map is indexed by the azimuth
//! relative to it. Camera yaw is the bearing of the view centre, pitch its elevation; image
//! right is yaw + 90°. Projections: perspective (horizontal field of view), fisheye (equidistant, the
//! field of view across the image's shorter side) and equirectangular (the whole sphere).
//! Display: x = exposure · radiance, y = 1 − exp(−x) per channel, then sRGB (docs/rendering.md).

use crate::display::{display_code, exposure_from_ev100, sky_percentile, EXPOSURE_PERCENTILE};
use crate::error::{Error, Result};
use crate::model::SkyMap;
use crate::sun::SunDisc;
use rayon::prelude::*;

#[cfg(target_arch = "x86_64")]
mod avx2;
pub mod terrain;
use std::f32::consts::{FRAC_PI_2, PI};
use std::f64::consts as f64c;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Projection {
    Perspective,
    Fisheye,
    Equirect,
}

impl Projection {
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "perspective" => Ok(Projection::Perspective),
            "fisheye" => Ok(Projection::Fisheye),
            "equirect" => Ok(Projection::Equirect),
            _ => Err(Error::invalid(
                "projection",
                format!("'{s}' (expected perspective, fisheye or equirect)"),
            )),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    pub yaw_rad: f64,
    pub pitch_rad: f64,
    pub fov_rad: f64,
    pub projection: Projection,
    pub width: usize,
    pub height: usize,
}

impl Camera {
    pub fn validate(&self) -> Result<()> {
        if !(1..=16384).contains(&self.width) || !(1..=16384).contains(&self.height) {
            return Err(Error::invalid(
                "image size",
                format!(
                    "{}x{} (each side must be 1..=16384)",
                    self.width, self.height
                ),
            ));
        }
        if !(self.fov_rad.is_finite()
            && self.fov_rad > 0.0
            && self.fov_rad < std::f64::consts::PI * 2.0)
        {
            return Err(Error::invalid(
                "field of view",
                format!("{}° must lie in (0, 360)", self.fov_rad.to_degrees()),
            ));
        }
        if self.projection == Projection::Perspective
            && self.fov_rad >= std::f64::consts::PI * 0.999
        {
            return Err(Error::invalid(
                "field of view",
                "a perspective view needs less than 180°",
            ));
        }
        if !(self.yaw_rad.is_finite()
            && self.pitch_rad.is_finite()
            && self.pitch_rad.abs() <= std::f64::consts::FRAC_PI_2)
        {
            return Err(Error::invalid(
                "camera",
                "yaw must be finite and pitch within -90..=90°",
            ));
        }
        Ok(())
    }

    /// World direction through the centre of pixel (x, y); `None` outside a fisheye circle.
    /// (The renderers reuse one basis per frame; this is for slow paths.)
    pub fn pixel_direction(&self, x: usize, y: usize) -> Option<[f32; 3]> {
        self.direction(&basis(self), x, y)
    }

    #[inline]
    fn direction(&self, basis: &Basis, x: usize, y: usize) -> Option<[f32; 3]> {
        let (w, h) = (self.width as f32, self.height as f32);
        let (px, py) = (x as f32 + 0.5, y as f32 + 0.5);
        match self.projection {
            Projection::Perspective => {
                let u = (2.0 * px / w - 1.0) * basis.tan_half;
                let v = (1.0 - 2.0 * py / h) * basis.tan_half * h / w;
                Some(normalise(add3(
                    basis.forward,
                    add3(scale3(basis.right, u), scale3(basis.up, v)),
                )))
            }
            Projection::Fisheye => {
                let m = w.min(h);
                let (u, v) = ((2.0 * px - w) / m, (h - 2.0 * py) / m);
                let r = (u * u + v * v).sqrt();
                let angle = r * basis.half_fov;
                if angle > PI || r > 1.0 + 1e-6 {
                    return None;
                }
                let (s, c) = angle.sin_cos();
                let (du, dv) = if r > 0.0 { (u / r, v / r) } else { (0.0, 0.0) };
                Some(add3(
                    scale3(basis.forward, c),
                    add3(scale3(basis.right, s * du), scale3(basis.up, s * dv)),
                ))
            }
            Projection::Equirect => {
                // Bearing grows to the right, as in the other projections (right = yaw + 90°).
                let azimuth = bearing_f32(self.yaw_rad) + (px / w - 0.5) * 2.0 * PI;
                let elevation = FRAC_PI_2 - py / h * PI;
                let (se, ce) = elevation.sin_cos();
                Some([ce * azimuth.sin(), ce * azimuth.cos(), se])
            }
        }
    }
}

struct Basis {
    forward: [f32; 3],
    right: [f32; 3],
    up: [f32; 3],
    tan_half: f32,
    half_fov: f32,
}

fn add3(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
fn scale3(a: [f32; 3], s: f32) -> [f32; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}
fn normalise(a: [f32; 3]) -> [f32; 3] {
    let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    scale3(a, 1.0 / n)
}

/// A bearing folded to [0, 2π) in f64 before the cast, so any finite bearing (even 1e308,
/// infinite as an f32) is a direction; NaN or infinite → 0 (north).
#[inline]
fn bearing_f32(rad: f64) -> f32 {
    if rad.is_finite() {
        rad.rem_euclid(f64c::TAU) as f32
    } else {
        0.0
    }
}

/// Camera axes in the world frame: forward at (yaw, pitch), right at bearing yaw + 90° on the
/// horizon, up = right × forward.
fn basis(camera: &Camera) -> Basis {
    let (sy, cy) = bearing_f32(camera.yaw_rad).sin_cos();
    let (sp, cp) = (camera.pitch_rad as f32).sin_cos();
    let forward = [cp * sy, cp * cy, sp];
    let right = [cy, -sy, 0.0];
    let up = [-sp * sy, -sp * cy, cp];
    Basis {
        forward,
        right,
        up,
        tan_half: (camera.fov_rad as f32 * 0.5).tan(),
        half_fov: camera.fov_rad as f32 * 0.5,
    }
}

/// Exposure choice.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Exposure {
    /// 1 / (98th-percentile sky luminance): eye adaptation.
    Auto,
    /// Photographic EV100 (saturation at 1.2 · 2^EV cd/m²).
    Ev100(f64),
}

impl Exposure {
    /// The linear multiplier for radiance in W·m⁻²·sr⁻¹.
    pub fn scale(&self, map: &SkyMap) -> f64 {
        match self {
            Exposure::Auto => {
                1.0 / sky_percentile(
                    &map.axes,
                    map.altitude_m,
                    &map.values,
                    3,
                    EXPOSURE_PERCENTILE,
                )
            }
            Exposure::Ev100(ev) => exposure_from_ev100(*ev),
        }
    }
}

/// Viewpoint and sun of a render.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scene {
    pub sun_elevation_rad: f64,
    pub sun_azimuth_rad: f64,
    /// Sun-disc centre radiance (linear sRGB, W·m⁻²·sr⁻¹); zeros to omit the disc.
    pub sun_radiance: [f32; 3],
    /// The disc's size and limb darkening (a model's [`crate::SkyModel::sun`]).
    pub sun_disc: SunDisc,
}

/// Fast |atan2(y, x)| (max error 2e-6 rad): Hastings' 11th-degree odd polynomial for atan on
/// [0, 1] (Approximations for Digital Computers, 1955) plus octant folding.
#[inline]
fn abs_atan2(y: f32, x: f32) -> f32 {
    let (ax, ay) = (x.abs(), y.abs());
    let (mn, mx) = (ax.min(ay), ax.max(ay));
    if mx == 0.0 {
        return 0.0;
    }
    let a = mn / mx;
    let s = a * a;
    let p = ((((-0.011_721_2 * s + 0.052_653_32) * s - 0.116_432_87) * s + 0.193_543_46) * s
        - 0.332_623_47)
        * s
        + 0.999_977_26;
    let mut r = a * p;
    if ay > ax {
        r = FRAC_PI_2 - r;
    }
    if x < 0.0 {
        r = PI - r;
    }
    r
}

/// Sky-map texels padded to four lanes (RGB, 0) and multiplied by a gain (the exposure, for
/// display renders), so a bilinear lookup is four 4-wide loads and multiply-adds.
fn padded_texels(map: &SkyMap, gain: f32) -> Vec<[f32; 4]> {
    map.values
        .chunks_exact(3)
        .map(|t| [t[0] * gain, t[1] * gain, t[2] * gain, 0.0])
        .collect()
}

/// Bilinear lookup at fractional (column, row) of padded texels (the per-pixel hot path).
#[inline(always)]
fn lookup(texels: &[[f32; 4]], columns: usize, rows: usize, column: f32, row: f32) -> [f32; 3] {
    let c = column.clamp(0.0, (columns - 1) as f32);
    let r = row.clamp(0.0, (rows - 1) as f32);
    let (i, j) = ((c as usize).min(columns - 2), (r as usize).min(rows - 2));
    let (fi, fj) = (c - i as f32, r - j as f32);
    let p = j * columns + i;
    let (a, b, c, d) = (
        texels[p],
        texels[p + 1],
        texels[p + columns],
        texels[p + columns + 1],
    );
    let mut out = [0.0; 4];
    for k in 0..4 {
        let top = a[k] + (b[k] - a[k]) * fi;
        let bottom = c[k] + (d[k] - c[k]) * fi;
        out[k] = top + (bottom - top) * fj;
    }
    [out[0], out[1], out[2]]
}

/// Per-frame constants of the sun disc ([`Scene::sun_geometry`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SunGeometry {
    /// Unit direction to the disc's centre, world frame.
    pub direction: [f32; 3],
    /// cos ρ, ρ the disc's angular radius.
    pub cos_radius: f32,
}

impl Scene {
    /// The sun's direction in the world frame and the cosine of the disc's radius: once per
    /// frame, for [`Self::add_sun_disc`].
    pub fn sun_geometry(&self) -> SunGeometry {
        SunGeometry {
            direction: crate::convention::direction(self.sun_azimuth_rad, self.sun_elevation_rad)
                .map(|v| v as f32),
            cos_radius: (self.sun_disc.angular_radius_rad as f32).cos(),
        }
    }

    /// Adds the limb-darkened solar disc (radiance × [`SunDisc::limb_factor`]) where the unit
    /// direction `d` falls inside it.
    #[inline]
    pub fn add_sun_disc(&self, rgb: &mut [f32; 3], d: [f32; 3], sun: &SunGeometry, gain: f32) {
        let s = sun.direction;
        let cos_sun = d[0] * s[0] + d[1] * s[1] + d[2] * s[2];
        if cos_sun > sun.cos_radius {
            let limb = self.sun_disc.limb_factor(cos_sun.min(1.0).acos() as f64) as f32;
            for c in 0..3 {
                rgb[c] += self.sun_radiance[c] * gain * limb;
            }
        }
    }
}

/// Fast asin (max error 2e-8 rad over [−1, 1]): Abramowitz & Stegun 4.4.46,
/// asin x = π/2 − √(1 − x) Σ a_k x^k for x ≥ 0, odd symmetry for x < 0.
#[inline]
fn fast_asin(x: f32) -> f32 {
    let a = x.abs().min(1.0);
    let p = ((((((-0.001_262_491_1 * a + 0.006_670_09) * a - 0.017_088_126) * a + 0.030_891_88)
        * a
        - 0.050_174_305)
        * a
        + 0.088_978_99)
        * a
        - 0.214_598_8)
        * a
        + FRAC_PI_2;
    let r = FRAC_PI_2 - (1.0 - a).sqrt() * p;
    if x < 0.0 {
        -r
    } else {
        r
    }
}

/// Pixels per side of the blocks over which the perspective path interpolates angles.
const BLOCK: usize = 8;

/// Per-frame constants of the sky-map lookup.
struct Lookup {
    texels: Vec<[f32; 4]>,

    azimuth_count: usize,
    elevation_count: usize,
    delta: f32,
    cos_sun_az: f32,
    sin_sun_az: f32,
    sun: SunGeometry,
    scene: Scene,
    gain: f32,
}

impl Lookup {
    fn new(map: &SkyMap, scene: &Scene, gain: f32) -> Self {
        let (sin_sun_az, cos_sun_az) = bearing_f32(scene.sun_azimuth_rad).sin_cos();
        Lookup {
            texels: padded_texels(map, gain),
            azimuth_count: map.axes.azimuth_count,
            elevation_count: map.axes.elevation_count,
            delta: map.axes.horizon_elevation_rad(map.altitude_m) as f32,
            cos_sun_az,
            sin_sun_az,
            sun: scene.sun_geometry(),
            scene: *scene,
            gain,
        }
    }

    /// (signed relative azimuth θ ∈ [−π, π], elevation) of a direction. The sign (the side of
    /// the sun's vertical plane) keeps θ smooth across that plane, so blocks there interpolate
    /// too; the map, mirror-symmetric, is looked up at |θ|.
    #[inline]
    fn angles(&self, d: [f32; 3]) -> (f32, f32) {
        // Relative bearing θ = α − α_sun of d = (cos e sin α, cos e cos α, sin e):
        // cos θ ∝ d_y cos α_sun + d_x sin α_sun, sin θ ∝ d_x cos α_sun − d_y sin α_sun.
        let rx = d[1] * self.cos_sun_az + d[0] * self.sin_sun_az;
        let ry = d[0] * self.cos_sun_az - d[1] * self.sin_sun_az;
        let theta = abs_atan2(ry, rx);
        (if ry < 0.0 { -theta } else { theta }, fast_asin(d[2]))
    }

    /// Fractional sky-map (column, row) of (θ, elevation): the inverse mappings of
    /// `TableAxes::azimuth_coord` and `elevation_coord`, branch-free so that loops over pixels
    /// vectorise.
    #[inline(always)]
    fn coords(&self, theta: f32, elevation: f32) -> (f32, f32) {
        let delta = self.delta;
        let column =
            (-1.0 + (1.0 + 8.0 / PI * theta.abs()).sqrt()) * 0.5 * (self.azimuth_count - 1) as f32;
        let above = elevation >= delta;
        let span = if above {
            FRAC_PI_2 - delta
        } else {
            delta + FRAC_PI_2
        };
        let offset = ((elevation - delta).abs().min(span) / span).sqrt();
        let f = 0.5 + if above { 0.5 * offset } else { -0.5 * offset };
        (column, f * (self.elevation_count - 1) as f32)
    }

    /// Sky radiance (times the gain) at (θ, elevation).
    #[inline(always)]
    fn sky(&self, theta: f32, elevation: f32) -> [f32; 3] {
        let (column, row) = self.coords(theta, elevation);
        lookup(
            &self.texels,
            self.azimuth_count,
            self.elevation_count,
            column,
            row,
        )
    }

    /// Sky plus sun disc for one direction, computed exactly.
    #[inline]
    fn exact(&self, d: [f32; 3]) -> [f32; 3] {
        let (theta, elevation) = self.angles(d);
        let mut rgb = self.sky(theta, elevation);
        if elevation > self.delta {
            self.scene.add_sun_disc(&mut rgb, d, &self.sun, self.gain);
        }
        rgb
    }
}

/// How a render stores a pixel's radiance (already multiplied by the render's gain).
trait PixelEncoder: Sync {
    type Pixel: Send;
    fn encode(&self, rgb: [f32; 3]) -> Self::Pixel;
    /// Fills an interpolated block (BLOCK pixels wide, `rows` high, row `dy` at
    /// `out[dy * stride..]`, corner angles as in `render_pixels`) by a vector kernel; false
    /// where there is none (the caller then goes pixel by pixel).
    fn block(
        &self,
        _lk: &Lookup,
        _corners: [(f32, f32); 4],
        _rows: usize,
        _out: &mut [Self::Pixel],
        _stride: usize,
    ) -> bool {
        false
    }
}

struct LinearEncoder;

impl PixelEncoder for LinearEncoder {
    type Pixel = [f32; 3];
    fn encode(&self, rgb: [f32; 3]) -> [f32; 3] {
        rgb
    }
}

struct DisplayEncoder<'a> {
    curve: &'a DisplayCurve,
    simd: bool,
}

impl PixelEncoder for DisplayEncoder<'_> {
    type Pixel = [u8; 3];
    #[inline(always)]
    fn encode(&self, rgb: [f32; 3]) -> [u8; 3] {
        rgb.map(|v| self.curve.code(v))
    }
    fn block(
        &self,
        lk: &Lookup,
        corners: [(f32, f32); 4],
        rows: usize,
        out: &mut [[u8; 3]],
        stride: usize,
    ) -> bool {
        #[cfg(target_arch = "x86_64")]
        if self.simd {
            // SAFETY: `simd` is only set where `avx2::available()` said so.
            unsafe { avx2::display_block(lk, self.curve, corners, rows, out, stride) };
            return true;
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = (lk, corners, rows, out, stride);
        false
    }
}

/// Whether the display path may use this CPU's vector kernel.
fn simd_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        avx2::available()
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Linear radiance per pixel (row-major, RGB), sky from `map` plus the sun disc.
pub fn render_linear(map: &SkyMap, scene: &Scene, camera: &Camera) -> Result<Vec<[f32; 3]>> {
    camera.validate()?;
    let mut pixels = vec![[0.0f32; 3]; camera.width * camera.height];
    render_pixels(map, scene, camera, 1.0, &mut pixels, &LinearEncoder);
    Ok(pixels)
}

/// The six faces of a cube map in file order, each a 90° × 90° perspective view of the camera
/// convention: (name, yaw rad, pitch rad). Side faces have world up at the top of the image; the
/// up face (pitch 90°, yaw 0) has south at the top, the down face north (docs/rendering.md).
pub const CUBE_FACES: [(&str, f64, f64); 6] = [
    ("+x east", f64c::FRAC_PI_2, 0.0),
    ("-x west", -f64c::FRAC_PI_2, 0.0),
    ("+y north", 0.0, 0.0),
    ("-y south", f64c::PI, 0.0),
    ("+z up", 0.0, f64c::FRAC_PI_2),
    ("-z down", 0.0, -f64c::FRAC_PI_2),
];

/// The camera of cube-map face `face` (index into [`CUBE_FACES`]) at `size` × `size` pixels.
pub fn cube_face_camera(face: usize, size: usize) -> Camera {
    let (_, yaw_rad, pitch_rad) = CUBE_FACES[face.min(5)];
    Camera {
        yaw_rad,
        pitch_rad,
        fov_rad: f64c::FRAC_PI_2,
        projection: Projection::Perspective,
        width: size,
        height: size,
    }
}

/// Lays six square faces of `size` pixels side by side: a strip 6·size wide and size high,
/// faces in [`CUBE_FACES`] order, row-major.
pub fn cube_strip<P: Copy + Default>(faces: &[Vec<P>], size: usize) -> Vec<P> {
    let mut out = vec![P::default(); 6 * size * size];
    for (f, face) in faces.iter().enumerate().take(6) {
        for y in 0..size {
            let row = &face[y * size..(y + 1) * size];
            out[y * 6 * size + f * size..y * 6 * size + (f + 1) * size].copy_from_slice(row);
        }
    }
    out
}

/// A cube map of linear radiance (sky + sun disc) as a [`cube_strip`]: an environment map for
/// image-based lighting or reflections.
pub fn render_cubemap_linear(map: &SkyMap, scene: &Scene, size: usize) -> Result<Vec<[f32; 3]>> {
    let faces = (0..6)
        .map(|f| render_linear(map, scene, &cube_face_camera(f, size)))
        .collect::<Result<Vec<_>>>()?;
    Ok(cube_strip(&faces, size))
}

/// Which code draws the interpolated blocks of a display frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kernel {
    /// The CPU's vector kernel where it has one (x86-64 with AVX2 and FMA), else scalar.
    Auto,
    /// The scalar path: the vector kernel's reference, for tests and benchmarks.
    Scalar,
}

/// A display frame (row-major 8-bit sRGB through the tone curve of [`DisplayCurve`]) written
/// into `frame`, which is resized to the camera's pixels and can be reused from frame to
/// frame: the whole per-frame CPU path of an application, with no linear intermediate image.
pub fn render_display_into(
    map: &SkyMap,
    scene: &Scene,
    camera: &Camera,
    exposure_scale: f64,
    curve: &DisplayCurve,
    kernel: Kernel,
    frame: &mut Vec<[u8; 3]>,
) -> Result<()> {
    let simd = kernel == Kernel::Auto && simd_available();
    camera.validate()?;
    frame.resize(camera.width * camera.height, [0; 3]);
    let encoder = DisplayEncoder { curve, simd };
    render_pixels(map, scene, camera, exposure_scale as f32, frame, &encoder);
    Ok(())
}

/// Renders `gain` × radiance through `encoder` into `out` (camera already validated; pixels
/// outside a fisheye circle are left as they are).
///
/// Perspective views interpolate the two angles (signed azimuth and elevation, not the map
/// coordinates, whose mappings are steep at the horizon) bilinearly over 8 × 8 pixel blocks,
/// where both vary smoothly; blocks across the anti-sun half of the sun's vertical plane
/// (where signed azimuth wraps), near the zenith or nadir (where azimuth is singular) or near
/// the sun's disc are computed per pixel.
fn render_pixels<E: PixelEncoder>(
    map: &SkyMap,
    scene: &Scene,
    camera: &Camera,
    gain: f32,
    out: &mut [E::Pixel],
    encoder: &E,
) {
    let b = basis(camera);
    let lk = Lookup::new(map, scene, gain);
    let w = camera.width;
    if camera.projection != Projection::Perspective {
        out.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
            for (x, px) in row.iter_mut().enumerate() {
                if let Some(d) = camera.direction(&b, x, y) {
                    *px = encoder.encode(lk.exact(d));
                }
            }
        });
        return;
    }
    // Angular size of a block, for the sun test.
    let block_angle = (camera.fov_rad as f32) * BLOCK as f32 / w as f32;
    let near_sun = (scene.sun_disc.angular_radius_rad as f32 + 2.0 * block_angle)
        .min(PI)
        .cos();
    let blocks = w.div_ceil(BLOCK);
    // Directions and angles at the block corners, computed once (neighbouring bands share a
    // row of them); the grid extends one block past the right and bottom edges.
    let corners: Vec<([f32; 3], (f32, f32))> = (0..=camera.height.div_ceil(BLOCK))
        .into_par_iter()
        .flat_map_iter(|by| {
            let (b, lk) = (&b, &lk);
            (0..=blocks).map(move |bx| {
                let d = camera
                    .direction(b, bx * BLOCK, by * BLOCK)
                    .unwrap_or([0.0, 0.0, 1.0]);
                (d, lk.angles(d))
            })
        })
        .collect();
    out.par_chunks_mut(w * BLOCK)
        .enumerate()
        .for_each(|(by, band)| {
            let y0 = by * BLOCK;
            let rows = band.len() / w;
            let top = &corners[by * (blocks + 1)..(by + 1) * (blocks + 1)];
            let bottom = &corners[(by + 1) * (blocks + 1)..(by + 2) * (blocks + 1)];
            for bx in 0..blocks {
                let c = [top[bx], top[bx + 1], bottom[bx], bottom[bx + 1]];
                // Signed θ wraps from π to −π across the anti-sun half of the vertical plane.
                let wrap =
                    c.iter().any(|k| k.1 .0 > FRAC_PI_2) && c.iter().any(|k| k.1 .0 < -FRAC_PI_2);
                let pole = c.iter().any(|k| k.0[2].abs() > 0.98);
                let sun = c.iter().any(|k| {
                    let s = lk.sun.direction;
                    k.0[0] * s[0] + k.0[1] * s[1] + k.0[2] * s[2] > near_sun
                });
                let x0 = bx * BLOCK;
                let x1 = (x0 + BLOCK).min(w);
                if wrap || pole || sun {
                    for dy in 0..rows {
                        for x in x0..x1 {
                            if let Some(d) = camera.direction(&b, x, y0 + dy) {
                                band[dy * w + x] = encoder.encode(lk.exact(d));
                            }
                        }
                    }
                    continue;
                }
                let angles = c.map(|k| k.1);
                if x1 - x0 == BLOCK && encoder.block(&lk, angles, rows, &mut band[x0..], w) {
                    continue;
                }
                let inv = 1.0 / BLOCK as f32;
                for dy in 0..rows {
                    let fy = dy as f32 * inv;
                    let (t0, e0) = (
                        c[0].1 .0 + (c[2].1 .0 - c[0].1 .0) * fy,
                        c[0].1 .1 + (c[2].1 .1 - c[0].1 .1) * fy,
                    );
                    let (t1, e1) = (
                        c[1].1 .0 + (c[3].1 .0 - c[1].1 .0) * fy,
                        c[1].1 .1 + (c[3].1 .1 - c[1].1 .1) * fy,
                    );
                    let row = &mut band[dy * w + x0..dy * w + x1];
                    // Map coordinates of the row's pixels first (a loop that vectorises), then
                    // the lookups.
                    let mut coords = [(0.0f32, 0.0f32); BLOCK];
                    for (k, xy) in coords.iter_mut().enumerate() {
                        let fx = k as f32 * inv;
                        *xy = lk.coords(t0 + (t1 - t0) * fx, e0 + (e1 - e0) * fx);
                    }
                    for (px, (column, r)) in row.iter_mut().zip(coords) {
                        *px = encoder.encode(lookup(
                            &lk.texels,
                            lk.azimuth_count,
                            lk.elevation_count,
                            column,
                            r,
                        ));
                    }
                }
            }
        });
}

/// A table mapping exposed linear values to 8-bit display codes through the tone curve and
/// sRGB encoding, indexed by the float's exponent and top 10 mantissa bits (log spacing of
/// 1/1024 per entry, < 0.1 code of error; no exp, pow or sqrt per pixel).
pub struct DisplayCurve {
    /// Codes per bin, then 255 (values ≥ `MAX_X`), then three bytes of padding (the vector
    /// kernel gathers 4-byte words).
    table: Vec<u8>,
}

impl DisplayCurve {
    /// Values below 2^−16 display as 0 (they encode to < 0.05 code), above 16 as 255.
    const MIN_BITS: u32 = 0x3780_0000; // 2^-16
    const MAX_X: f32 = 16.0;
    const SHIFT: u32 = 13;

    /// Index of the saturated entry (255), just past the bins.
    fn saturated_index(&self) -> usize {
        self.table.len() - 4
    }

    pub fn new() -> Self {
        let n = ((Self::MAX_X.to_bits() - Self::MIN_BITS) >> Self::SHIFT) as usize;
        let table = (0..n)
            .map(|i| {
                // The bin's centre in log space.
                let lo = f32::from_bits(Self::MIN_BITS + ((i as u32) << Self::SHIFT)) as f64;
                let hi = f32::from_bits(Self::MIN_BITS + (((i + 1) as u32) << Self::SHIFT)) as f64;
                display_code((lo * hi).sqrt())
            })
            .chain([255, 0, 0, 0])
            .collect();
        DisplayCurve { table }
    }

    #[inline]
    pub fn code(&self, x: f32) -> u8 {
        if x.is_nan() || x < f32::from_bits(Self::MIN_BITS) {
            return 0;
        }
        if x >= Self::MAX_X {
            return 255;
        }
        self.table[((x.to_bits() - Self::MIN_BITS) >> Self::SHIFT) as usize]
    }
}

impl Default for DisplayCurve {
    fn default() -> Self {
        Self::new()
    }
}

/// Exposes, tone-maps and encodes linear pixels to 8-bit sRGB.
pub fn to_srgb8(pixels: &[[f32; 3]], exposure_scale: f64, curve: &DisplayCurve) -> Vec<u8> {
    let k = exposure_scale as f32;
    let mut out = vec![0u8; pixels.len() * 3];
    out.par_chunks_mut(3 * 1024)
        .zip(pixels.par_chunks(1024))
        .for_each(|(o, p)| {
            for (dst, px) in o.chunks_exact_mut(3).zip(p) {
                for c in 0..3 {
                    dst[c] = curve.code(k * px[c]);
                }
            }
        });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_atan2_is_accurate() {
        for i in 0..1000 {
            let a = i as f32 / 1000.0 * 2.0 * PI;
            let (y, x) = (a.sin() * 3.0, a.cos() * 3.0);
            let want = y.atan2(x).abs();
            assert!((abs_atan2(y, x) - want).abs() < 5e-6, "{a}");
        }
    }

    /// A sky map with structure in both directions, values 0.9–4.4.
    fn synthetic_map() -> SkyMap {
        use crate::axes::TableAxes;
        let axes = TableAxes {
            altitude_count: 2,
            altitude_min_m: 0.0,
            altitude_max_m: 20e3,
            sun_elevation_count: 2,
            sun_elevation_min_rad: -0.2,
            sun_elevation_max_rad: 1.5,
            azimuth_count: 64,
            elevation_count: 64,
            bottom_radius_m: 6360e3,
        };
        let values = (0..64 * 64 * 3)
            .map(|i| 1.0 + ((i / 3) % 64) as f32 * 0.05 + ((i / 192) as f32 * 0.1).sin())
            .collect();
        SkyMap {
            axes,
            altitude_m: 7000.0,
            sun_elevation_rad: 0.3,
            space_elevation_rad: f64::INFINITY,
            values,
        }
    }

    #[test]
    fn block_interpolation_matches_the_exact_path() {
        // Seen at a real frame's pixel pitch (the interpolation error is quadratic in the
        // block's angular size).
        let map = synthetic_map();
        let scene = Scene {
            sun_elevation_rad: 0.3,
            sun_azimuth_rad: 0.2,
            sun_radiance: [1e4; 3],
            sun_disc: SunDisc::default(),
        };
        for (yaw, pitch) in [(0.0, 0.0), (2.0, 0.6), (-1.0, -0.4), (0.2, 1.3)] {
            let camera = Camera {
                yaw_rad: yaw,
                pitch_rad: pitch,
                fov_rad: 1.2,
                projection: Projection::Perspective,
                width: 1280,
                height: 720,
            };
            let fast = render_linear(&map, &scene, &camera).unwrap();
            let b = basis(&camera);
            let lk = Lookup::new(&map, &scene, 1.0);
            let mut worst = 0.0f32;
            for y in 0..camera.height {
                for x in 0..camera.width {
                    let exact = lk.exact(camera.direction(&b, x, y).unwrap());
                    for k in 0..3 {
                        worst = worst.max(
                            (fast[y * camera.width + x][k] - exact[k]).abs()
                                / exact[k].abs().max(1.0),
                        );
                    }
                }
            }
            // 0.5 %: well under one 8-bit code; the largest errors sit on the horizon row.
            assert!(worst < 5e-3, "yaw {yaw} pitch {pitch}: {worst}");
        }
    }

    #[test]
    fn simd_display_matches_scalar() {
        if !simd_available() {
            eprintln!("no AVX2 on this CPU: the vector kernel is not used, nothing to compare");
            return;
        }
        let map = synthetic_map();
        let scene = Scene {
            sun_elevation_rad: 0.3,
            sun_azimuth_rad: 0.2,
            sun_radiance: [1e4; 3],
            sun_disc: SunDisc::default(),
        };
        let curve = DisplayCurve::new();
        for (yaw, pitch, width) in [(0.0, 0.0, 1280), (2.0, 0.6, 1283), (-1.0, -0.4, 640)] {
            let camera = Camera {
                yaw_rad: yaw,
                pitch_rad: pitch,
                fov_rad: 1.2,
                projection: Projection::Perspective,
                width,
                height: 361,
            };
            let (mut fast, mut slow) = (vec![], vec![]);
            render_display_into(&map, &scene, &camera, 0.4, &curve, Kernel::Auto, &mut fast)
                .unwrap();
            render_display_into(
                &map,
                &scene,
                &camera,
                0.4,
                &curve,
                Kernel::Scalar,
                &mut slow,
            )
            .unwrap();
            let mut differing = 0;
            for (f, s) in fast.iter().zip(&slow) {
                for c in 0..3 {
                    // Rounding order differs (FMA), so a value on a bin edge may move one code.
                    assert!(f[c].abs_diff(s[c]) <= 1, "yaw {yaw}: {f:?} vs {s:?}");
                    differing += (f[c] != s[c]) as usize;
                }
            }
            assert!(
                differing * 1000 < fast.len() * 3,
                "yaw {yaw}: {differing} codes differ"
            );
        }
    }

    #[test]
    fn cube_faces_see_their_axes() {
        // The centre pixel of each face looks along its axis, and the six faces tile the
        // sphere: every direction is inside exactly one face's frustum.
        let axes = [
            [1.0, 0.0, 0.0],
            [-1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, -1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
        ];
        for (f, axis) in axes.iter().enumerate() {
            let d = cube_face_camera(f, 65).pixel_direction(32, 32).unwrap();
            for k in 0..3 {
                assert!((d[k] - axis[k]).abs() < 1e-6, "face {f}: {d:?}");
            }
        }
        // Side faces: image top is world up; up face: image top is south (−y).
        let top = cube_face_camera(2, 65).pixel_direction(32, 0).unwrap();
        assert!(top[2] > 0.6, "{top:?}");
        let top = cube_face_camera(4, 65).pixel_direction(32, 0).unwrap();
        assert!(top[1] < -0.6, "{top:?}");
        let map = synthetic_map();
        let scene = Scene {
            sun_elevation_rad: 0.3,
            sun_azimuth_rad: 0.2,
            sun_radiance: [0.0; 3],
            sun_disc: SunDisc::default(),
        };
        let strip = render_cubemap_linear(&map, &scene, 16).unwrap();
        assert_eq!(strip.len(), 6 * 16 * 16);
        // Face 2's pixel (5, 7) sits at column 2·16 + 5 of row 7.
        let face = render_linear(&map, &scene, &cube_face_camera(2, 16)).unwrap();
        assert_eq!(strip[7 * 96 + 32 + 5], face[7 * 16 + 5]);
    }

    #[test]
    fn fast_asin_is_accurate() {
        for i in 0..=2000 {
            let x = -1.0 + i as f32 / 1000.0;
            assert!((fast_asin(x) - x.asin()).abs() < 1e-6, "{x}");
        }
    }

    #[test]
    fn display_curve_matches_the_formula() {
        let c = DisplayCurve::new();
        for i in 0..4000 {
            let x = 1e-6 * 1.005f64.powi(i);
            let want = 255.0 * crate::display::srgb_encode(crate::display::tone_map(x));
            assert!((c.code(x as f32) as f64 - want).abs() <= 0.6, "{x}");
        }
        assert_eq!(c.code(-1.0), 0);
        assert_eq!(c.code(f32::NAN), 0);
        assert_eq!(c.code(100.0), 255);
    }
}
