//! Mutation fuzzing on the stable toolchain, run by `cargo test` (docs/reliability.md).
//!
//! Six targets, each fed mutants of valid inputs (bit flips, byte overwrites with interesting
//! values, insertions, deletions, duplicated ranges, truncation; for the binary formats also
//! header-JSON field swaps with extreme numbers and a fixed checksum, so mutants reach the
//! checks behind the CRC): the container reader via the model and table readers, the
//! atmosphere TOML, the query CSV reader and the HTTP request parser and responder. A target
//! fails on a panic (the input is saved under `target/fuzz-failures/`) or on an accepted input
//! whose answers are not finite.
//!
//! Bounded: each target runs `SKYSVD_FUZZ_ITERATIONS` cases (default 50 000) or
//! `SKYSVD_FUZZ_SECONDS` seconds (default 10), whichever ends first; raise both for a longer
//! run. Deterministic for a given `SKYSVD_FUZZ_SEED`.

use serde_json::Value;
use skysvd::atmosphere::AtmosphereConfig;
use skysvd::axes::TableAxes;
use skysvd::model::{FactorGroup, Precision, SkyModel, Transform};
use skysvd::sun::SunDisc;
use skysvd::table::{ChannelSet, SkyTable};
use std::panic::AssertUnwindSafe;
use std::time::{Duration, Instant};

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

fn env_number(key: &str, default: u64) -> u64 {
    std::env::var(key)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// Bytes that often break parsers.
const INTERESTING: &[u8] = &[
    0, 1, 0x7f, 0x80, 0xff, b'"', b'\\', b'{', b'}', b',', b'.', b'-', b'e', b'\n', b'\r', b' ',
    b'9',
];

/// Numbers that often break arithmetic, as JSON/TOML/CSV text.
const NUMBERS: &[&str] = &[
    "0",
    "-0",
    "-1",
    "1e308",
    "-1e308",
    "1e-320",
    "4294967295",
    "18446744073709551615",
    "9007199254740993",
    "1e38",
    "3.5e38",
    "65504",
    "0.5",
    "nan",
    "inf",
    "-inf",
    "1e400",
    "2",
];

/// One random mutation of `data` in place.
fn mutate(rng: &mut Rng, data: &mut Vec<u8>) {
    let n = data.len();
    match rng.below(7) {
        0 if n > 0 => {
            let i = rng.below(n);
            data[i] ^= 1 << rng.below(8);
        }
        1 if n > 0 => {
            let i = rng.below(n);
            data[i] = INTERESTING[rng.below(INTERESTING.len())];
        }
        2 => {
            let i = rng.below(n + 1);
            let len = 1 + rng.below(16);
            let bytes: Vec<u8> = (0..len).map(|_| rng.next() as u8).collect();
            data.splice(i..i, bytes);
        }
        3 if n > 0 => {
            let i = rng.below(n);
            let len = (1 + rng.below(64)).min(n - i);
            data.drain(i..i + len);
        }
        4 if n > 1 => {
            let i = rng.below(n);
            let len = (1 + rng.below(256)).min(n - i);
            let copy = data[i..i + len].to_vec();
            let j = rng.below(data.len() + 1);
            data.splice(j..j, copy);
        }
        5 if n > 0 => data.truncate(rng.below(n)),
        _ => {
            // Overwrite a run with a number's text.
            let text = NUMBERS[rng.below(NUMBERS.len())].as_bytes();
            let i = rng.below(n + 1);
            let end = (i + text.len()).min(n);
            data.splice(i..end, text.iter().copied());
        }
    }
}

/// CRC-32 (IEEE) as the container stores it.
fn crc32(data: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in data {
        crc ^= b as u32;
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

fn fix_crc(bytes: &mut [u8]) {
    if bytes.len() >= 4 {
        let n = bytes.len() - 4;
        let crc = crc32(&bytes[..n]);
        bytes[n..].copy_from_slice(&crc.to_le_bytes());
    }
}

/// Replaces a random number or value of the JSON header with an extreme one, keeping the
/// header's length (when it fits) and fixing the checksum.
fn mutate_header(rng: &mut Rng, bytes: &mut [u8]) {
    if bytes.len() < 20 {
        return;
    }
    let h = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    if 16 + h > bytes.len() {
        return;
    }
    // (A header damaged by an earlier mutation may parse as a bare number or string.)
    let Ok(mut header @ Value::Object(_)) = serde_json::from_slice::<Value>(&bytes[16..16 + h])
    else {
        return;
    };
    // Room for longer values: a string the readers do not use.
    header["radiance_unit"] = "".into();
    let mut paths = vec![];
    collect_leaves(&header, &mut vec![], &mut paths);
    if paths.is_empty() {
        return;
    }
    let path = &paths[rng.below(paths.len())];
    let replacement: Value = match rng.below(4) {
        0 => Value::Null,
        1 => serde_json::from_str(NUMBERS[rng.below(8)]).unwrap_or(Value::Null),
        2 => Value::String("x".into()),
        _ => serde_json::json!([1, 2]),
    };
    if let Some(slot) = leaf_mut(&mut header, path) {
        *slot = replacement;
    }
    let text = serde_json::to_string(&header).unwrap_or_default();
    if text.len() <= h {
        let mut padded = text.into_bytes();
        padded.resize(h, b' ');
        bytes[16..16 + h].copy_from_slice(&padded);
    }
    fix_crc(bytes);
}

fn collect_leaves(v: &Value, path: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                path.push(k.clone());
                collect_leaves(x, path, out);
                path.pop();
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                path.push(i.to_string());
                collect_leaves(x, path, out);
                path.pop();
            }
        }
        _ => out.push(path.clone()),
    }
}

fn leaf_mut<'a>(v: &'a mut Value, path: &[String]) -> Option<&'a mut Value> {
    let mut v = v;
    for p in path {
        v = match v {
            Value::Object(m) => m.get_mut(p)?,
            Value::Array(a) => a.get_mut(p.parse::<usize>().ok()?)?,
            _ => return None,
        };
    }
    Some(v)
}

/// Runs `target` on mutants of the seeds; returns (executions, accepted inputs).
fn fuzz(name: &str, seeds: &[Vec<u8>], binary: bool, target: impl Fn(&[u8]) -> bool) -> (u64, u64) {
    let iterations = env_number("SKYSVD_FUZZ_ITERATIONS", 50_000);
    let budget = Duration::from_secs(env_number("SKYSVD_FUZZ_SECONDS", 10));
    let mut rng =
        Rng(env_number("SKYSVD_FUZZ_SEED", 0x5EED_F022) ^ crc32(name.as_bytes()) as u64 | 1);
    let start = Instant::now();
    let (mut runs, mut accepted) = (0u64, 0u64);
    while runs < iterations && start.elapsed() < budget {
        let mut input = seeds[rng.below(seeds.len())].clone();
        let rounds = 1 + rng.below(4);
        for _ in 0..rounds {
            if binary && rng.below(3) == 0 {
                mutate_header(&mut rng, &mut input);
            } else {
                mutate(&mut rng, &mut input);
                if binary && rng.below(2) == 0 {
                    fix_crc(&mut input);
                }
            }
        }
        let outcome = std::panic::catch_unwind(AssertUnwindSafe(|| target(&input)));
        runs += 1;
        match outcome {
            Ok(true) => accepted += 1,
            Ok(false) => {}
            Err(_) => {
                let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                    .join("../../target/fuzz-failures");
                let _ = std::fs::create_dir_all(&dir);
                let file = dir.join(format!("{name}-{runs}.bin"));
                let _ = std::fs::write(&file, &input);
                panic!(
                    "fuzz target {name} panicked on case {runs}; input saved to {}",
                    file.display()
                );
            }
        }
    }
    eprintln!(
        "fuzz {name}: {runs} executions in {:.1} s, {accepted} accepted, 0 crashes",
        start.elapsed().as_secs_f64()
    );
    (runs, accepted)
}

fn axes() -> TableAxes {
    TableAxes {
        altitude_count: 3,
        altitude_min_m: 0.0,
        altitude_max_m: 20000.0,
        sun_elevation_count: 4,
        sun_elevation_min_rad: (-12f64).to_radians(),
        sun_elevation_max_rad: 90f64.to_radians(),
        azimuth_count: 8,
        elevation_count: 8,
        bottom_radius_m: 6_360_000.0,
    }
}

fn model_seed(precision: Precision, transform: Transform) -> Vec<u8> {
    let a = axes();
    let (terms, rows, cols) = (6, a.rows(), a.directions() * 3);
    let mut m = SkyModel {
        axes: a,
        top_radius_m: 6_420_000.0,
        precision,
        transform,
        atmosphere_name: "rayleigh".into(),
        atmosphere_hash: 7,
        conditions: Default::default(),
        condition_grid: Default::default(),
        row_scale: (0..rows).map(|r| 1.0 + r as f32 * 0.1).collect(),
        groups: vec![FactorGroup::whole_map(
            &a,
            terms,
            (0..rows * terms)
                .map(|i| 1.0 / (1 + i % terms) as f32)
                .collect(),
            (0..terms * cols)
                .map(|i| 0.5 + 0.3 * (i as f32 * 0.37).sin())
                .collect(),
        )],
        column_scale: vec![1.0; cols],
        sun_transmittance: (0..rows * 3).map(|i| (i % 5) as f32 / 5.0).collect(),
        toa_irradiance_rgb: [500.0, 480.0, 450.0],
        sun: SunDisc::default(),
        aerial: None,
        codec: Default::default(),
    };
    m.groups[0].round(precision);
    m.to_bytes()
}

/// A family of two ozone columns (format version 3): the seed's rows twice, the second
/// condition's scaled.
fn family_seed() -> Vec<u8> {
    let mut m = SkyModel::from_bytes("seed", model_seed(Precision::Q8, Transform::Gamma)).unwrap();
    m.condition_grid = skysvd::conditions::ConditionGrid {
        axes: vec![skysvd::conditions::ConditionAxis {
            condition: 1,
            values: vec![200.0, 450.0],
        }],
    };
    m.conditions.ozone_du = Some(200.0);
    let half = |v: &[f32]| v.iter().map(|x| 0.5 * x).collect::<Vec<f32>>();
    m.row_scale = [m.row_scale.clone(), half(&m.row_scale)].concat();
    m.sun_transmittance = [m.sun_transmittance.clone(), half(&m.sun_transmittance)].concat();
    let s = m.groups[0].s.clone();
    m.groups[0].s = [s.clone(), s].concat();
    m.groups[0].round(Precision::Q8);
    m.to_bytes()
}

fn table_seed() -> Vec<u8> {
    let a = axes();
    let config = AtmosphereConfig::preset("rayleigh").unwrap();
    let entries = a.rows() * a.directions() * 3;
    SkyTable {
        axes: a,
        channels: ChannelSet::Rgb,
        atmosphere_name: config.name.clone(),
        atmosphere_hash: config.hash(),
        atmosphere_toml: config.to_toml(),
        top_radius_m: config.top_radius_m,
        radiance: (0..entries)
            .map(|i| (i as f32 * 0.01).sin().abs())
            .collect(),
        sun_transmittance: (0..a.rows() * 3).map(|i| (i % 7) as f32 / 7.0).collect(),
        toa_irradiance: vec![500.0, 480.0, 450.0],
        aerial: None,
        // (Samples of any values: the reader checks their blocks, not their physics.)
        offgrid: Some(skysvd::eval::OffGridReference {
            sky: skysvd::eval::SkySamples {
                skies: 2,
                directions: 3,
                samples: (0..6)
                    .map(|i| skysvd::eval::SkySample {
                        altitude_m: 100.0 * i as f64,
                        sun_elevation_rad: 0.1,
                        azimuth_rad: 0.5,
                        elevation_rad: 0.2,
                        radiance: [0.1, 0.2, 0.3],
                    })
                    .collect(),
            },
            segments: None,
        }),
    }
    .to_bytes()
}

fn all_finite(v: &[f32]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// An accepted model must answer finite values (the reader's reconstruction bound).
fn exercise_model(m: &SkyModel) {
    for (h, sun, az, el) in [
        (0.0, 0.3, 0.0, 0.1),
        (1e308, -1e308, 1e308, f64::NAN),
        (5000.0, 1.5, 3.0, -1.5),
    ] {
        let map = m.sky_map(h, sun);
        assert!(all_finite(&map.values), "sky map not finite");
        assert!(all_finite(&map.radiance(az, el)));
        assert!(all_finite(&m.sun_radiance(h, sun)));
        assert!(all_finite(&map.irradiance([0.0, 0.0, 1.0], az)));
        assert!(all_finite(map.sh9(az).as_flattened()));
    }
    // A family at any conditions (clamped; a refused request leaves it as it was).
    let mut f = m.clone();
    for v in [f64::NAN, -1e308, 1e308, 0.0] {
        let _ = f.set_conditions(&skysvd::conditions::Conditions {
            visibility_km: Some(v),
            ozone_du: Some(v),
            ground_albedo: Some(v),
        });
        let _ = f.set_conditions(&skysvd::conditions::Conditions {
            ozone_du: Some(v),
            ..Default::default()
        });
        assert!(
            all_finite(&f.sky_map(1000.0, 0.2).values),
            "family sky map not finite"
        );
    }
}

#[test]
fn fuzz_container_reader() {
    use skysvd::container::Container;
    let seeds = vec![table_seed(), model_seed(Precision::Q8, Transform::Gamma)];
    fuzz("container", &seeds, true, |b| {
        let magic: &[u8; 8] = if b.starts_with(b"SKYTABLE") {
            b"SKYTABLE"
        } else {
            b"SKYSVDMD"
        };
        match Container::decode("fuzz", b.to_vec(), magic, 1) {
            Ok(c) => {
                // Any block request is answered or refused, never out of bounds.
                for (name, dtype) in [
                    ("radiance", "f32"),
                    ("s", "f16"),
                    ("t_q8", "u8"),
                    ("x", "f32"),
                ] {
                    let _ = c.block(name, dtype, &[3, 4, 8, 8, 3]);
                    let _ = c.f32_block(name, &[usize::MAX, 2]);
                    let _ = c.f16_block(name, &[2, 3]);
                }
                true
            }
            Err(_) => false,
        }
    });
}

#[test]
fn fuzz_model_reader() {
    let seeds = vec![
        model_seed(Precision::Q8, Transform::Gamma),
        model_seed(Precision::F16, Transform::Log),
        model_seed(Precision::F32, Transform::Linear),
        family_seed(),
    ];
    for s in &seeds {
        SkyModel::from_bytes("seed", s.clone()).unwrap();
    }
    let (runs, accepted) = fuzz("model", &seeds, true, |b| {
        match SkyModel::from_bytes("fuzz", b.to_vec()) {
            Ok(m) => {
                exercise_model(&m);
                true
            }
            Err(e) => {
                assert!(!e.to_string().is_empty());
                false
            }
        }
    });
    assert!(runs > 0 && accepted < runs);
}

#[test]
fn fuzz_table_reader() {
    let seeds = vec![table_seed()];
    SkyTable::from_bytes("seed", seeds[0].clone()).unwrap();
    fuzz("table", &seeds, true, |b| {
        match SkyTable::from_bytes("fuzz", b.to_vec()) {
            Ok(t) => {
                if t.channels == ChannelSet::Rgb {
                    assert!(all_finite(&t.sky_map_at(1000.0, 0.2).values));
                }
                true
            }
            Err(_) => false,
        }
    });
}

#[test]
fn fuzz_atmosphere_toml() {
    let seeds: Vec<Vec<u8>> = skysvd::atmosphere::PRESETS
        .iter()
        .map(|p| AtmosphereConfig::preset(p).unwrap().to_toml().into_bytes())
        .collect();
    fuzz("atmosphere", &seeds, false, |b| {
        let Ok(text) = std::str::from_utf8(b) else {
            return false;
        };
        match AtmosphereConfig::from_toml(text, "fuzz.toml") {
            Ok(c) => {
                let bytes = skysvd::budget::solve_bytes(&c);
                assert!(bytes.is_finite() && bytes > 0.0, "estimate {bytes}");
                // Sampling the medium (not solving) must succeed for a validated file.
                skysvd::atmosphere::Medium::new(c).unwrap();
                true
            }
            Err(e) => {
                assert!(e.to_string().contains("fuzz.toml"));
                false
            }
        }
    });
}

#[test]
fn fuzz_query_csv() {
    let header = "altitude_m,sun_elevation_deg,view_azimuth_deg,view_elevation_deg\n";
    let seeds = vec![
        format!("{header}0,30,0,10\n1000.5, -5 ,1e308,90\n\n20000,90,-720,-90\r\n").into_bytes(),
        format!("\u{feff}{header}1,2,3,4").into_bytes(),
    ];
    fuzz("query-csv", &seeds, false, |b| {
        let Ok(mut reader) = crate::query::CsvReader::new(std::io::Cursor::new(b.to_vec())) else {
            return false;
        };
        let mut any = false;
        while let Ok(rows) = reader.chunk(7) {
            if rows.is_empty() {
                break;
            }
            for r in rows {
                let v = r.view;
                assert!(v.altitude_m.is_finite() && v.sun_elevation_rad.is_finite());
                assert!((0.0..=std::f64::consts::TAU).contains(&v.view_azimuth_rad));
                any = true;
            }
        }
        any
    });
}

#[test]
fn fuzz_http_requests() {
    let seeds: Vec<Vec<u8>> = [
        "GET /model.skysvd?x=1 HTTP/1.1\r\nHost: localhost:8123\r\nConnection: keep-alive",
        "HEAD / HTTP/1.0\r\nUser-Agent: x",
        "GET /../Cargo.toml HTTP/1.1\r\nHost: 127.0.0.1:8123\r\nAccept: */*",
        "POST / HTTP/1.1\r\nHost: [::1]:8123\r\nContent-Length: 0",
    ]
    .iter()
    .map(|s| s.as_bytes().to_vec())
    .collect();
    let local: std::net::SocketAddr = "127.0.0.1:8123".parse().unwrap();
    let model = std::sync::Arc::new(vec![1u8; 100]);
    fuzz(
        "http",
        &seeds,
        false,
        |b| match crate::http::parse_request(b) {
            Ok(req) => {
                let handler = |p: &str| -> crate::http::Answer<Vec<u8>> {
                    if p == "/model.skysvd" {
                        (200, "application/octet-stream", model.to_vec())
                    } else {
                        (404, "text/plain", b"no".to_vec())
                    }
                };
                let reply = crate::http::respond(&req, local, &handler);
                if let Some(host) = &req.host {
                    if !crate::http::host_allowed(host, local) {
                        assert_eq!(reply.status, 403);
                    }
                }
                true
            }
            Err(r) => {
                assert!([400, 413, 505].contains(&r.status));
                false
            }
        },
    );
}
