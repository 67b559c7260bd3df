//! The failures of issue #10 ("Hardening"), each as a regression test: outputs that must not
//! replace special files, resource limits refused before any work, readers that accept only
//! what the writers produce, no NaN in any output, readable messages. Models and tables are
//! made here from the library (small synthetic factors, no solve) unless a test needs physics.

use skysvd::atmosphere::AtmosphereConfig;
use skysvd::axes::TableAxes;
use skysvd::model::{Precision, SkyModel, Transform};
use skysvd::sun::SunDisc;
use skysvd::table::{ChannelSet, SkyTable};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_skysvd"));
    c.env(
        "SKYSVD_CACHE_DIR",
        std::env::temp_dir().join("skysvd-hardening-cache"),
    );
    c
}

fn run(args: &[&str], stdin: &[u8]) -> Output {
    run_env(args, stdin, &[])
}

fn run_env(args: &[&str], stdin: &[u8], env: &[(&str, &str)]) -> Output {
    let mut cmd = bin();
    cmd.args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    for (k, v) in env {
        cmd.env(k, v);
    }
    let mut child = cmd.spawn().unwrap();
    let mut stdin_pipe = child.stdin.take().unwrap();
    let data = stdin.to_vec();
    // A writer thread: the child may exit before reading it all.
    let writer = std::thread::spawn(move || {
        let _ = stdin_pipe.write_all(&data);
    });
    let out = child.wait_with_output().unwrap();
    let _ = writer.join();
    out
}

/// Runs and expects failure with exit status 1, `needle` on stderr, no panic.
#[track_caller]
fn fails(args: &[&str], stdin: &[u8], needle: &str) -> String {
    let out = run(args, stdin);
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
    assert!(
        err.contains(needle),
        "{args:?}: '{err}' should mention '{needle}'"
    );
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    err
}

#[track_caller]
fn succeeds(args: &[&str], stdin: &[u8]) -> Output {
    let out = run(args, stdin);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// A fresh directory per test.
fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("skysvd-hardening-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn s(p: &Path) -> String {
    p.to_str().unwrap().to_string()
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    v.sort();
    v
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

/// A small gamma model with smooth positive factors (what compress writes, in shape).
fn model(precision: Precision) -> SkyModel {
    let a = axes();
    let terms = 6;
    let cols = a.directions() * 3;
    let rows = a.rows();
    SkyModel {
        axes: a,
        top_radius_m: 6_420_000.0,
        terms,
        precision,
        transform: Transform::Gamma,
        atmosphere_name: "rayleigh".into(),
        atmosphere_hash: AtmosphereConfig::preset("rayleigh").unwrap().hash(),
        row_scale: (0..rows).map(|r| 1.0 + r as f32 * 0.1).collect(),
        s: (0..rows * terms)
            .map(|i| 1.0 / (1.0 + (i % terms) as f32) * (1.0 + 0.01 * (i / terms) as f32))
            .collect(),
        t: (0..terms * cols)
            .map(|i| 0.5 + 0.3 * ((i as f32) * 0.37).sin() / (1 + i / cols) as f32)
            .collect(),
        quantisers: vec![],
        column_scale: (0..cols).map(|c| 1.0 + 0.5 * (c % 3) as f32).collect(),
        sun_transmittance: (0..rows * 3)
            .map(|i| 0.2 + 0.7 * (i % 5) as f32 / 5.0)
            .collect(),
        toa_irradiance_rgb: [500.0, 480.0, 450.0],
        sun: SunDisc::default(),
    }
}

/// The model's bytes as the writer makes them (q8 requantises the later terms).
fn model_bytes(precision: Precision) -> Vec<u8> {
    let mut m = model(precision);
    let t = m.terms;
    m.quantisers = precision.round_factors(&mut m.s, &mut m.t, t);
    m.to_bytes()
}

/// A small rgb table of the rayleigh preset's atmosphere (synthetic radiance).
fn table() -> SkyTable {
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
            .map(|i| 0.05 + ((i as f32) * 0.013).sin().abs())
            .collect(),
        sun_transmittance: (0..a.rows() * 3).map(|i| (i % 7) as f32 / 7.0).collect(),
        toa_irradiance: vec![500.0, 480.0, 450.0],
    }
}

fn write_model(dir: &Path) -> PathBuf {
    let p = dir.join("m.skysvd");
    std::fs::write(&p, model_bytes(Precision::F16)).unwrap();
    p
}

fn strs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

const HEADER: &str = "altitude_m,sun_elevation_deg,view_azimuth_deg,view_elevation_deg\n";

// ---------------------------------------------------------------------------------------------
// Output safety
// ---------------------------------------------------------------------------------------------

#[cfg(unix)]
#[test]
fn outputs_never_replace_devices_fifos_or_directories() {
    use std::os::unix::fs::FileTypeExt;
    let d = scratch("special");
    let m = write_model(&d);
    let render = |out: &str| -> Vec<String> {
        vec![
            "render".into(),
            s(&m),
            "-q".into(),
            "--width".into(),
            "16".into(),
            "--height".into(),
            "8".into(),
            "-o".into(),
            out.into(),
        ]
    };
    // A device node (the reported `-o /dev/null` case) and a link to one: refused, left alone.
    let t = d.join("t.skytable");
    table().save(&t).unwrap();
    fails(
        &[
            "compress",
            "-q",
            &s(&t),
            "--offgrid-skies",
            "0",
            "-o",
            "/dev/null",
        ],
        b"",
        "device node",
    );
    assert!(std::fs::metadata("/dev/null")
        .unwrap()
        .file_type()
        .is_char_device());
    let dev = d.join("dev.png");
    std::os::unix::fs::symlink("/dev/null", &dev).unwrap();
    let v = render(&s(&dev));
    fails(&strs(&v), b"", "device node");
    assert!(std::fs::metadata("/dev/null")
        .unwrap()
        .file_type()
        .is_char_device());
    // A FIFO.
    let fifo = d.join("pipe.exr");
    assert!(Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    let v = render(&s(&fifo));
    fails(&strs(&v), b"", "FIFO");
    assert!(std::fs::symlink_metadata(&fifo)
        .unwrap()
        .file_type()
        .is_fifo());
    // A directory.
    let dir_out = d.join("out.png");
    std::fs::create_dir(&dir_out).unwrap();
    let v = render(&s(&dir_out));
    fails(&strs(&v), b"", "directory");
    assert!(dir_out.is_dir());
    // compress goes through the same writer.
    fails(
        &[
            "compress",
            "-q",
            &s(&t),
            "--offgrid-skies",
            "0",
            "-o",
            &s(&fifo),
        ],
        b"",
        "FIFO",
    );
    assert_eq!(
        names(&d),
        vec!["dev.png", "m.skysvd", "out.png", "pipe.exr", "t.skytable"]
    );
    std::fs::remove_dir_all(&d).unwrap();
}

#[cfg(unix)]
#[test]
fn symlinked_outputs_replace_the_file_they_name() {
    let d = scratch("symlink");
    let m = write_model(&d);
    let real = d.join("real.png");
    std::fs::write(&real, b"not yet an image").unwrap();
    let link = d.join("link.png");
    std::os::unix::fs::symlink("real.png", &link).unwrap();
    succeeds(
        &[
            "render",
            &s(&m),
            "-q",
            "--width",
            "16",
            "--height",
            "8",
            "-o",
            &s(&link),
        ],
        b"",
    );
    assert!(std::fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    assert_eq!(&std::fs::read(&real).unwrap()[1..4], b"PNG");
    std::os::unix::fs::symlink("nothing.png", d.join("dangling.png")).unwrap();
    fails(
        &[
            "render",
            &s(&m),
            "-q",
            "--width",
            "16",
            "--height",
            "8",
            "-o",
            &s(&d.join("dangling.png")),
        ],
        b"",
        "dangling",
    );
    assert_eq!(
        names(&d),
        vec!["dangling.png", "link.png", "m.skysvd", "real.png"]
    );
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn exr_output_uses_a_unique_temporary_and_keeps_unrelated_files() {
    let d = scratch("exr");
    let m = write_model(&d);
    // The old writer went through the fixed name X.tmp.exr and destroyed this file.
    let bystander = d.join("sky.tmp.exr");
    std::fs::write(&bystander, b"someone else's file").unwrap();
    let out = d.join("sky.exr");
    succeeds(
        &[
            "render",
            &s(&m),
            "-q",
            "--width",
            "16",
            "--height",
            "8",
            "-o",
            &s(&out),
        ],
        b"",
    );
    assert_eq!(std::fs::read(&bystander).unwrap(), b"someone else's file");
    assert_eq!(
        &std::fs::read(&out).unwrap()[..4],
        &[0x76, 0x2f, 0x31, 0x01]
    );
    assert_eq!(names(&d), vec!["m.skysvd", "sky.exr", "sky.tmp.exr"]);
    std::fs::remove_dir_all(&d).unwrap();
}

/// SIGINT/SIGTERM during a write: the temporary is removed, the target keeps its old contents,
/// the exit status is 128 + the signal.
#[cfg(unix)]
#[test]
fn interrupted_writes_remove_their_temporary() {
    let d = scratch("signal");
    let m = write_model(&d);
    let out = d.join("sky.exr");
    std::fs::write(&out, b"old").unwrap();
    for (signal, status) in [("TERM", 143), ("INT", 130)] {
        let mut child = bin()
            .args([
                "render",
                &s(&m),
                "-q",
                "--width",
                "16",
                "--height",
                "8",
                "-o",
                &s(&out),
            ])
            .env("SKYSVD_TEST_WRITE_PAUSE_MS", "20000")
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // Wait until the temporary exists (the write is paused before its rename).
        let start = std::time::Instant::now();
        let tmp = loop {
            if let Some(n) = names(&d).into_iter().find(|n| n.ends_with(".tmp")) {
                break n;
            }
            assert!(start.elapsed().as_secs() < 20, "no temporary appeared");
            std::thread::sleep(std::time::Duration::from_millis(10));
        };
        assert!(tmp.starts_with(".sky.exr."), "{tmp}");
        assert!(Command::new("kill")
            .args([&format!("-{signal}"), &child.id().to_string()])
            .status()
            .unwrap()
            .success());
        let code = child.wait().unwrap().code();
        assert_eq!(code, Some(status), "SIG{signal}");
        assert_eq!(names(&d), vec!["m.skysvd", "sky.exr"], "SIG{signal}");
        assert_eq!(std::fs::read(&out).unwrap(), b"old");
    }
    std::fs::remove_dir_all(&d).unwrap();
}
