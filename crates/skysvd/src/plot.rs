//! Small PNG charts for reports: the per-direction term map, error-vs-terms curves and the
//! singular-value spectrum. Tick labels use a built-in 3×5 pixel digit font; what each axis
//! means is stated in the docs beside the images.

use crate::axes::TableAxes;
use crate::error::{Error, Result};
use crate::eval::TermErrors;
use image::{Rgb, RgbImage};
use std::path::Path;

const GLYPHS: &[(char, [u8; 5])] = &[
    ('0', [0b111, 0b101, 0b101, 0b101, 0b111]),
    ('1', [0b010, 0b110, 0b010, 0b010, 0b111]),
    ('2', [0b111, 0b001, 0b111, 0b100, 0b111]),
    ('3', [0b111, 0b001, 0b111, 0b001, 0b111]),
    ('4', [0b101, 0b101, 0b111, 0b001, 0b001]),
    ('5', [0b111, 0b100, 0b111, 0b001, 0b111]),
    ('6', [0b111, 0b100, 0b111, 0b101, 0b111]),
    ('7', [0b111, 0b001, 0b010, 0b010, 0b010]),
    ('8', [0b111, 0b101, 0b111, 0b101, 0b111]),
    ('9', [0b111, 0b101, 0b111, 0b001, 0b111]),
    ('.', [0b000, 0b000, 0b000, 0b000, 0b010]),
    ('-', [0b000, 0b000, 0b111, 0b000, 0b000]),
    ('e', [0b000, 0b111, 0b111, 0b100, 0b111]),
];

fn text(img: &mut RgbImage, x: i64, y: i64, s: &str, scale: i64, colour: Rgb<u8>) {
    for (n, ch) in s.chars().enumerate() {
        let Some((_, rows)) = GLYPHS.iter().find(|(c, _)| *c == ch) else {
            continue;
        };
        for (r, bits) in rows.iter().enumerate() {
            for c in 0..3 {
                if bits & (0b100 >> c) != 0 {
                    for dy in 0..scale {
                        for dx in 0..scale {
                            put(
                                img,
                                x + (n as i64 * 4 + c) * scale + dx,
                                y + r as i64 * scale + dy,
                                colour,
                            );
                        }
                    }
                }
            }
        }
    }
}

fn put(img: &mut RgbImage, x: i64, y: i64, c: Rgb<u8>) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, c);
    }
}

fn line(img: &mut RgbImage, (x0, y0): (f64, f64), (x1, y1): (f64, f64), c: Rgb<u8>) {
    let steps = ((x1 - x0).abs().max((y1 - y0).abs()) as usize).max(1);
    for i in 0..=steps {
        let f = i as f64 / steps as f64;
        let (x, y) = (x0 + (x1 - x0) * f, y0 + (y1 - y0) * f);
        for d in [-1i64, 0, 1] {
            put(img, x as i64 + d, y as i64, c);
            put(img, x as i64, y as i64 + d, c);
        }
    }
}

/// Viridis-like ramp for t ∈ [0, 1].
fn ramp(t: f64) -> Rgb<u8> {
    let stops = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let x = t.clamp(0.0, 1.0) * (stops.len() - 1) as f64;
    let i = (x as usize).min(stops.len() - 2);
    let f = x - i as f64;
    let (a, b) = (stops[i], stops[i + 1]);
    Rgb([
        (a.0 + (b.0 - a.0) * f) as u8,
        (a.1 + (b.1 - a.1) * f) as u8,
        (a.2 + (b.2 - a.2) * f) as u8,
    ])
}

fn save(img: &RgbImage, path: &Path) -> Result<()> {
    let mut bytes = Vec::new();
    img.write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    )
    .map_err(|e| Error::Other(format!("{}: {e}", path.display())))?;
    crate::container::write_atomic(path, &bytes)
}

/// The sky map (zenith at the top, azimuth 0 = toward the sun at the left), each texel
/// coloured by the smallest term count meeting the error target there; white where none
/// does. A ramp with its end values is drawn on the right.
pub fn term_map_png(
    path: &Path,
    axes: &TableAxes,
    term_map: &[Option<usize>],
    max_terms: usize,
) -> Result<()> {
    let cell = 8u32;
    let (w, h) = (
        axes.azimuth_count as u32 * cell,
        axes.elevation_count as u32 * cell,
    );
    let mut img = RgbImage::from_pixel(w + 90, h.max(120), Rgb([255, 255, 255]));
    let lo = term_map.iter().flatten().min().copied().unwrap_or(1);
    let hi = term_map
        .iter()
        .flatten()
        .max()
        .copied()
        .unwrap_or(max_terms)
        .max(lo + 1);
    for j in 0..axes.elevation_count {
        for i in 0..axes.azimuth_count {
            let c = match term_map[j * axes.azimuth_count + i] {
                Some(l) => ramp((l - lo) as f64 / (hi - lo) as f64),
                None => Rgb([255, 255, 255]),
            };
            let y0 = (axes.elevation_count - 1 - j) as u32 * cell;
            for dy in 0..cell {
                for dx in 0..cell {
                    img.put_pixel(i as u32 * cell + dx, y0 + dy, c);
                }
            }
        }
    }
    for y in 0..h {
        let t = 1.0 - y as f64 / h as f64;
        for x in 0..16 {
            img.put_pixel(w + 10 + x, y, ramp(t));
        }
    }
    text(
        &mut img,
        w as i64 + 32,
        2,
        &hi.to_string(),
        3,
        Rgb([0, 0, 0]),
    );
    text(
        &mut img,
        w as i64 + 32,
        h as i64 - 16,
        &lo.to_string(),
        3,
        Rgb([0, 0, 0]),
    );
    save(&img, path)
}

/// Error (8-bit codes, log scale) against term count: fixed max (black), adaptive max (red),
/// adaptive 99.9th percentile (blue); the grey line is 1 code.
pub fn curve_png(path: &Path, curve: &[TermErrors]) -> Result<()> {
    let series: Vec<(Rgb<u8>, Vec<f64>)> = vec![
        (
            Rgb([0, 0, 0]),
            curve.iter().map(|e| e.fixed_max_code_error).collect(),
        ),
        (
            Rgb([200, 30, 30]),
            curve.iter().map(|e| e.adaptive_max_code_error).collect(),
        ),
        (
            Rgb([30, 60, 200]),
            curve.iter().map(|e| e.adaptive_p999_code_error).collect(),
        ),
    ];
    log_chart(path, &series, Some(1.0))
}

/// log10 of the singular values σ_k of the normalised table matrix against k.
pub fn singular_values_png(path: &Path, sigma: &[f64]) -> Result<()> {
    log_chart(path, &[(Rgb([30, 60, 200]), sigma.to_vec())], None)
}

fn log_chart(path: &Path, series: &[(Rgb<u8>, Vec<f64>)], reference: Option<f64>) -> Result<()> {
    let (w, h, left, bottom) = (640u32, 400u32, 60.0, 40.0);
    let mut img = RgbImage::from_pixel(w, h, Rgb([255, 255, 255]));
    let n = series.iter().map(|s| s.1.len()).max().unwrap_or(1).max(2);
    let values = series.iter().flat_map(|s| s.1.iter()).filter(|v| **v > 0.0);
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v.log10()), b.max(v.log10()))
    });
    let (lo, hi) = (
        lo.floor().clamp(-12.0, 0.0),
        hi.ceil().max(lo.floor() + 1.0),
    );
    let px = |k: f64| left + (w as f64 - left - 20.0) * (k - 1.0) / (n - 1) as f64;
    let py = |v: f64| {
        (h as f64 - bottom)
            - (h as f64 - bottom - 20.0) * (v.max(1e-300).log10().clamp(lo, hi) - lo) / (hi - lo)
    };
    let grey = Rgb([200, 200, 200]);
    for d in (lo as i64)..=(hi as i64) {
        let y = py(10f64.powi(d as i32));
        line(&mut img, (left, y), (w as f64 - 20.0, y), grey);
        text(
            &mut img,
            4,
            y as i64 - 7,
            &format!("{d}"),
            3,
            Rgb([0, 0, 0]),
        );
    }
    let step = ((n as f64 / 8.0).ceil() as usize).max(1);
    for k in (1..=n).step_by(step) {
        let x = px(k as f64);
        line(
            &mut img,
            (x, h as f64 - bottom),
            (x, h as f64 - bottom + 6.0),
            Rgb([0, 0, 0]),
        );
        text(
            &mut img,
            x as i64 - 4,
            h as i64 - 30,
            &k.to_string(),
            3,
            Rgb([0, 0, 0]),
        );
    }
    if let Some(r) = reference {
        line(
            &mut img,
            (left, py(r)),
            (w as f64 - 20.0, py(r)),
            Rgb([120, 120, 120]),
        );
    }
    for (c, s) in series {
        for (k, pair) in s.windows(2).enumerate() {
            line(
                &mut img,
                (px(k as f64 + 1.0), py(pair[0])),
                (px(k as f64 + 2.0), py(pair[1])),
                *c,
            );
        }
    }
    save(&img, path)
}
