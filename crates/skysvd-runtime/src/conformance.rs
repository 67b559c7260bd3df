//! Conformance vectors: for one model file, probe inputs with this runtime's outputs, which
//! every other implementation (C, Python, JavaScript, the GPU shaders) is tested against. The
//! runtime is the one implementation of each rule; the others are checked, not re-derived.
//!
//! The file is plain text, one record a line, fields separated by single spaces, numbers in
//! Rust's shortest round-trip form (docs/formats.md, "Conformance vectors"):
//!
//! ```text
//! skysvd-conformance 1
//! model <bytes> <the file's CRC-32: of every byte but the last 4, 8 hex digits> <terms> <transform> <precision>
//! tolerance <relative> <absolute W m^-2 sr^-1> <codes>
//! case <altitude_m> <sun_elevation_rad> <sun_azimuth_rad>
//! texel <row> <column> <r> <g> <b>                      sky map [row][column] of the case
//! radiance <relative_azimuth_rad> <elevation_rad> <r> <g> <b>
//! sun <radiance r g b> <irradiance r g b> <transmittance r g b>
//! l98 <luminance weight Y, W m^-2 sr^-1>                  the auto-exposure key
//! display <exposure_scale> <relative_azimuth_rad> <elevation_rad> <code r> <code g> <code b>
//! irradiance <nx> <ny> <nz> <r> <g> <b>                    world normal, sun at the case's bearing
//! sh9 <k> <r> <g> <b>                                     k = 0..8, world frame
//! aerial <relative_azimuth_rad> <elevation_rad> <distance_m> <inscatter r g b> <transmittance r g b>
//! surface <altitude_m> <sun_elevation_rad> <nx> <ny> <nz> <sun transmittance r g b> <sun irradiance r g b> <sky irradiance r g b>
//! ```
//!
//! `aerial` and `surface` records appear only for a model with an aerial perspective: the
//! segment's in-scatter and transmittance ([`crate::aerial::AerialVolume::aerial_perspective`]
//! at the case's viewpoint and sun), and the light at a surface point of the given altitude and
//! sun elevation for a world normal, sun at the case's bearing ([`crate::SkyModel::surface_light`]).
//!
//! Records after a `case` line belong to it. Radiance-like values compare within
//! `relative · |expected| + absolute`; display codes within `codes`.

use crate::convention::direction;
use crate::display::{display_code, sky_percentile, EXPOSURE_PERCENTILE};
use crate::model::SkyModel;
use std::f64::consts::{FRAC_PI_2, PI};
use std::fmt::Write;

/// Format version of the conformance file.
pub const CONFORMANCE_VERSION: u32 = 1;

/// Relative tolerance of radiance-like values: f32 sums in another order, or f64 ones.
pub const RELATIVE_TOLERANCE: f64 = 1e-4;
/// Absolute tolerance, W·m⁻²·sr⁻¹ (values near zero).
pub const ABSOLUTE_TOLERANCE: f64 = 1e-6;
/// Display codes may differ by one where a value sits on a rounding edge.
pub const CODE_TOLERANCE: u32 = 1;

/// A small deterministic generator (SplitMix64), so the vectors are the same on every machine.
struct Rng(u64);

impl Rng {
    fn next_unit(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_unit()
    }
}

fn rgb<T: std::fmt::Display>(v: &[T; 3]) -> String {
    format!("{} {} {}", v[0], v[1], v[2])
}

/// The conformance vectors of `model`, whose file is `file_bytes` (its size and CRC go into
/// the header so a test knows it reads the same file).
pub fn vectors(model: &SkyModel, file_bytes: &[u8]) -> String {
    let a = &model.axes;
    let mut out = String::new();
    let mut line = |s: String| {
        out.push_str(&s);
        out.push('\n');
    };
    line(format!("skysvd-conformance {CONFORMANCE_VERSION}"));
    line(format!(
        "model {} {:08x} {} {} {}",
        file_bytes.len(),
        // The file's stored checksum; a CRC over the whole file, checksum included, is the
        // same residue for every intact file and would tell models apart by size alone.
        crc32fast::hash(&file_bytes[..file_bytes.len().saturating_sub(4)]),
        model.terms(),
        model.transform.name(),
        model.precision.name()
    ));
    line(format!(
        "tolerance {RELATIVE_TOLERANCE} {ABSOLUTE_TOLERANCE} {CODE_TOLERANCE}"
    ));
    let mut rng = Rng(0x5eed_c0de_5c1e);
    let (h0, h1) = (a.altitude_min_m, a.altitude_max_m);
    let (s0, s1) = (a.sun_elevation_min_rad, a.sun_elevation_max_rad);
    // Grid ends, points between samples, and values outside the axes (which clamp).
    let altitudes = [
        h0,
        h0 + 0.013 * (h1 - h0),
        h0 + 0.37 * (h1 - h0),
        h1,
        h1 + 1000.0,
    ];
    let suns = [s0, -0.01, 0.02, 0.3, s1 - 0.1, s1 + 0.2];
    for (n, &h) in altitudes.iter().enumerate() {
        for (m, &sun) in suns.iter().enumerate() {
            let sun_az = rng.range(-PI, PI);
            line(format!("case {h} {sun} {sun_az}"));
            let map = model.sky_map(h, sun);
            for _ in 0..8 {
                let (j, i) = (
                    (rng.next_unit() * a.elevation_count as f64) as usize,
                    (rng.next_unit() * a.azimuth_count as f64) as usize,
                );
                let k = (j * a.azimuth_count + i) * 3;
                line(format!(
                    "texel {j} {i} {}",
                    rgb(&[map.values[k], map.values[k + 1], map.values[k + 2]])
                ));
            }
            let horizon = a.horizon_elevation_rad(map.altitude_m);
            let mut directions = vec![
                (0.0, FRAC_PI_2),
                (0.0, 0.0),
                (0.0, horizon + 1e-3),
                (PI, horizon - 1e-3),
                (-0.4, sun),
                (2.0 * PI + 0.3, -FRAC_PI_2),
            ];
            directions.extend((0..18).map(|_| {
                (
                    rng.range(-2.0 * PI, 2.0 * PI),
                    rng.range(-FRAC_PI_2, FRAC_PI_2),
                )
            }));
            for &(az, el) in &directions {
                line(format!("radiance {az} {el} {}", rgb(&map.radiance(az, el))));
            }
            line(format!(
                "sun {} {} {}",
                rgb(&model.sun_radiance(h, sun)),
                rgb(&model.sun_irradiance(h, sun)),
                rgb(&model.sun_transmittance(h, sun))
            ));
            let l98 = sky_percentile(a, map.altitude_m, &map.values, 3, EXPOSURE_PERCENTILE);
            line(format!("l98 {l98}"));
            // Stated exposures: the auto exposure, and two stops either side.
            let exposure = [1.0, 4.0, 0.25][(n + m) % 3] / l98;
            for &(az, el) in directions.iter().step_by(2) {
                let codes = map
                    .radiance(az, el)
                    .map(|v| display_code(exposure * v as f64));
                line(format!("display {exposure} {az} {el} {}", rgb(&codes)));
            }
            let mut normals = vec![
                [0.0, 0.0, 1.0],
                [0.0, 0.0, -1.0],
                [1.0, 0.0, 0.0],
                [0.0, -1.0, 0.0],
                direction(sun_az, 0.2),
            ];
            normals.push(direction(
                rng.range(-PI, PI),
                rng.range(-FRAC_PI_2, FRAC_PI_2),
            ));
            for n in normals {
                line(format!(
                    "irradiance {} {} {} {}",
                    n[0],
                    n[1],
                    n[2],
                    rgb(&map.irradiance(n, sun_az))
                ));
            }
            for (k, c) in map.sh9(sun_az).iter().enumerate() {
                line(format!("sh9 {k} {}", rgb(c)));
            }
            aerial_records(model, &map, sun_az, &mut rng, &mut line);
        }
    }
    out
}

/// A case's `aerial` and `surface` records (none without an aerial perspective): segments at
/// the eye, short, long, past the ray's end and in awkward directions (horizon, straight down);
/// surface points from sea level to above the axis.
fn aerial_records(
    model: &SkyModel,
    map: &crate::SkyMap,
    sun_az: f64,
    rng: &mut Rng,
    line: &mut impl FnMut(String),
) {
    let Some(volume) = model.aerial_volume(map.altitude_m, map.sun_elevation_rad) else {
        return;
    };
    let horizon = model.axes.horizon_elevation_rad(map.altitude_m);
    let mut segments = vec![
        (0.0, 0.0, 0.0),
        (0.0, horizon - 2e-3, 30e3),
        (0.3, horizon + 1e-3, 150e3),
        (PI, -FRAC_PI_2, 1e9),
        (1.0, 0.2, 1e30),
        (-2.0, -0.05, 2500.0),
    ];
    segments.extend((0..10).map(|_| {
        (
            rng.range(-PI, PI),
            rng.range(-FRAC_PI_2, FRAC_PI_2),
            10f64.powf(rng.range(2.0, 6.0)),
        )
    }));
    for (az, el, d) in segments {
        let ap = volume.aerial_perspective(map, az, el, d);
        line(format!(
            "aerial {az} {el} {d} {} {}",
            rgb(&ap.inscatter),
            rgb(&ap.transmittance)
        ));
    }
    let a = &model.axes;
    for h in [
        a.altitude_min_m,
        1234.5,
        0.5 * a.altitude_max_m,
        a.altitude_max_m + 500.0,
    ] {
        let sun = map.sun_elevation_rad + rng.range(-0.01, 0.01);
        let n = direction(rng.range(-PI, PI), rng.range(0.0, FRAC_PI_2));
        let Ok(light) = model.surface_light(h, sun) else {
            return;
        };
        line(format!(
            "surface {h} {sun} {} {} {} {} {} {}",
            n[0],
            n[1],
            n[2],
            rgb(&light.sun_transmittance),
            rgb(&light.sun_irradiance),
            rgb(&light.sky_irradiance(n, sun_az))
        ));
    }
}

/// One parsed record: its kind and numbers (the header's words are kept as text).
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    pub kind: String,
    pub fields: Vec<String>,
}

impl Record {
    /// Field `i` as a number (NaN where it is not one: a test then fails on it).
    pub fn number(&self, i: usize) -> f64 {
        self.fields
            .get(i)
            .and_then(|f| f.parse().ok())
            .unwrap_or(f64::NAN)
    }
}

/// Splits a conformance file into records (for tests of this and other implementations).
pub fn parse(text: &str) -> Vec<Record> {
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let mut words = l.split(' ');
            Record {
                kind: words.next().unwrap_or("").to_string(),
                fields: words.map(str::to_string).collect(),
            }
        })
        .collect()
}

/// The viewpoint of a `case` record and its reconstructed map.
struct Case {
    altitude_m: f64,
    sun_elevation_rad: f64,
    sun_azimuth_rad: f64,
    map: crate::SkyMap,
}

/// What the runtime answers to one record of a case: (values, index of the record's first
/// expected field, whether they are display codes); `None` for an unknown kind.
fn answer(model: &SkyModel, c: &Case, r: &Record) -> Option<(Vec<f64>, usize, bool)> {
    let f = |v: [f32; 3]| v.iter().map(|x| *x as f64).collect::<Vec<_>>();
    let (h, sun, map) = (c.altitude_m, c.sun_elevation_rad, &c.map);
    Some(match r.kind.as_str() {
        "texel" => {
            let k = (r.number(0) as usize * map.axes.azimuth_count + r.number(1) as usize) * 3;
            let v = map.values.get(k..k + 3).unwrap_or(&[f32::NAN; 3]);
            (v.iter().map(|x| *x as f64).collect(), 2, false)
        }
        "radiance" => (f(map.radiance(r.number(0), r.number(1))), 2, false),
        "sun" => {
            let mut v = f(model.sun_radiance(h, sun));
            v.extend(f(model.sun_irradiance(h, sun)));
            v.extend(f(model.sun_transmittance(h, sun)));
            (v, 0, false)
        }
        "l98" => {
            let l98 = sky_percentile(
                &map.axes,
                map.altitude_m,
                &map.values,
                3,
                EXPOSURE_PERCENTILE,
            );
            (vec![l98], 0, false)
        }
        "display" => {
            let e = r.number(0);
            let rgb = map.radiance(r.number(1), r.number(2));
            (
                rgb.iter()
                    .map(|v| display_code(e * *v as f64) as f64)
                    .collect(),
                3,
                true,
            )
        }
        "irradiance" => {
            let n = [r.number(0), r.number(1), r.number(2)];
            (f(map.irradiance(n, c.sun_azimuth_rad)), 3, false)
        }
        "sh9" => {
            let sh = map.sh9(c.sun_azimuth_rad);
            let k = r.number(0) as usize;
            (sh.get(k).map_or(vec![f64::NAN; 3], |v| f(*v)), 1, false)
        }
        "aerial" => {
            let volume = model.aerial_volume(h, sun)?;
            let ap = volume.aerial_perspective(map, r.number(0), r.number(1), r.number(2));
            let mut v = f(ap.inscatter);
            v.extend(f(ap.transmittance));
            (v, 3, false)
        }
        "surface" => {
            let light = model.surface_light(r.number(0), r.number(1)).ok()?;
            let n = [r.number(2), r.number(3), r.number(4)];
            let mut v = f(light.sun_transmittance);
            v.extend(f(light.sun_irradiance));
            v.extend(f(light.sky_irradiance(n, c.sun_azimuth_rad)));
            (v, 5, false)
        }
        _ => return None,
    })
}

/// Checks a conformance file against `model` through the runtime's public API, as the other
/// implementations do: the count of values checked, or the records that disagree.
pub fn check(model: &SkyModel, text: &str) -> std::result::Result<usize, Vec<String>> {
    let mut failures = vec![];
    let mut checked = 0;
    let mut tol = (
        RELATIVE_TOLERANCE,
        ABSOLUTE_TOLERANCE,
        CODE_TOLERANCE as f64,
    );
    let mut case: Option<Case> = None;
    for r in parse(text) {
        match r.kind.as_str() {
            "skysvd-conformance" | "model" => continue,
            "tolerance" => tol = (r.number(0), r.number(1), r.number(2)),
            "case" => {
                let (h, sun) = (r.number(0), r.number(1));
                case = Some(Case {
                    altitude_m: h,
                    sun_elevation_rad: sun,
                    sun_azimuth_rad: r.number(2),
                    map: model.sky_map(h, sun),
                });
            }
            _ => {
                let Some((got, first, codes)) = case.as_ref().and_then(|c| answer(model, c, &r))
                else {
                    failures.push(format!("unexpected record '{r}'"));
                    continue;
                };
                for (k, g) in got.iter().enumerate() {
                    let want = r.number(first + k);
                    let bound = if codes {
                        tol.2
                    } else {
                        tol.0 * want.abs() + tol.1
                    };
                    checked += 1;
                    let within = (g - want).abs() <= bound; // false for NaN too
                    if !within {
                        failures.push(format!("{r}: value {k} is {g}, expected {want}"));
                        break;
                    }
                }
            }
        }
    }
    if failures.is_empty() {
        Ok(checked)
    } else {
        Err(failures)
    }
}

impl std::fmt::Display for Record {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.kind)?;
        for w in &self.fields {
            f.write_char(' ')?;
            f.write_str(w)?;
        }
        Ok(())
    }
}
