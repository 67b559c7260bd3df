//! The failures of issue #10 ("Hardening"), each as a regression test: outputs that must not
//! replace special files, resource limits refused before any work, readers that accept only
//! what the writers produce, no NaN in any output, readable messages. Models and tables are
//! made here from the library (small synthetic factors, no solve) unless a test needs physics.

use skysvd::atmosphere::AtmosphereConfig;
use skysvd::axes::TableAxes;
use skysvd::model::{FactorGroup, Precision, SkyModel, Transform};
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
        precision,
        transform: Transform::Gamma,
        atmosphere_name: "rayleigh".into(),
        atmosphere_hash: AtmosphereConfig::preset("rayleigh").unwrap().hash(),
        conditions: Default::default(),
        condition_grid: Default::default(),
        row_scale: (0..rows).map(|r| 1.0 + r as f32 * 0.1).collect(),
        groups: vec![FactorGroup::whole_map(
            &a,
            terms,
            (0..rows * terms)
                .map(|i| 1.0 / (1.0 + (i % terms) as f32) * (1.0 + 0.01 * (i / terms) as f32))
                .collect(),
            (0..terms * cols)
                .map(|i| 0.5 + 0.3 * ((i as f32) * 0.37).sin() / (1 + i / cols) as f32)
                .collect(),
        )],
        column_scale: (0..cols).map(|c| 1.0 + 0.5 * (c % 3) as f32).collect(),
        sun_transmittance: (0..rows * 3)
            .map(|i| 0.2 + 0.7 * (i % 5) as f32 / 5.0)
            .collect(),
        toa_irradiance_rgb: [500.0, 480.0, 450.0],
        sun: SunDisc::default(),
        aerial: None,
        // Stored as they are: the mutants below patch the blocks' raw bytes.
        codec: skysvd::model::Codec::None,
    }
}

/// The model's bytes as the writer makes them (q8 requantises the later terms).
fn model_bytes(precision: Precision) -> Vec<u8> {
    let mut m = model(precision);
    m.groups[0].round(precision);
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
        aerial: None,
        offgrid: None,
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

// ---------------------------------------------------------------------------------------------
// Resource limits, checked before any work
// ---------------------------------------------------------------------------------------------

fn rayleigh() -> AtmosphereConfig {
    AtmosphereConfig::preset("rayleigh").unwrap()
}

fn write_toml(dir: &Path, name: &str, config: &AtmosphereConfig) -> String {
    let p = dir.join(name);
    std::fs::write(&p, config.to_toml()).unwrap();
    s(&p)
}

/// Every `[sampling]` count at its documented maximum, 1e5 wavelengths, a 1e15 m top radius:
/// refused with what was asked, what it needs, the limit and the flag — within a second.
#[test]
fn documented_maxima_are_refused_not_aborted() {
    let d = scratch("maxima");
    let mut c = rayleigh();
    let sp = &mut c.sampling;
    sp.ray_points_per_panel = 64;
    sp.solver_points_per_panel = 64;
    sp.sphere_sky_elevations = 256;
    sp.sphere_ground_elevations = 256;
    sp.sphere_azimuths = 512;
    sp.source_radii = 256;
    sp.source_sun_cosines = 256;
    sp.source_view_cosines = 256;
    sp.source_azimuths = 256;
    let maxed = write_toml(&d, "max.toml", &c);
    let row = format!("{HEADER}0,30,0,10\n");
    let t = std::time::Instant::now();
    let e = fails(
        &["query", "-q", "--max-memory", "4G", "--atmosphere", &maxed],
        row.as_bytes(),
        "--max-memory",
    );
    assert!(
        e.contains("would need about") && e.contains("TB") && e.contains("4.3 GB"),
        "{e}"
    );
    assert!(e.contains("source table 256x256x256x256"), "{e}");
    fails(
        &[
            "bake",
            "-q",
            "--max-memory",
            "4G",
            "--atmosphere",
            &maxed,
            "-o",
            &s(&d.join("x")),
        ],
        b"",
        "--max-memory",
    );
    assert!(
        t.elapsed().as_secs() < 10,
        "refusals must come before the work"
    );

    let mut c = rayleigh();
    c.sampling.wavelengths_nm = (0..100_000).map(|i| 360.0 + i as f64 * 0.0047).collect();
    let many = write_toml(&d, "many.toml", &c);
    fails(
        &["query", "-q", "--atmosphere", &many],
        row.as_bytes(),
        "at most 1000",
    );

    let mut c = rayleigh();
    c.top_radius_m = 1e15;
    let tall = write_toml(&d, "tall.toml", &c);
    let e = fails(
        &["query", "-q", "--atmosphere", &tall],
        row.as_bytes(),
        "top_radius_m",
    );
    assert!(e.contains("1e15") && e.contains("1000000 m"), "{e}");
    assert!(!d.join("x").exists());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn huge_bakes_and_renders_are_refused_before_the_solve() {
    let d = scratch("huge");
    let t = std::time::Instant::now();
    let e = fails(
        &[
            "bake",
            "-q",
            "--max-memory",
            "8G",
            "--altitudes",
            "4096",
            "--sun-elevations",
            "4096",
            "--sky-map",
            "4096x4096",
            "-o",
            &s(&d.join("t.skytable")),
        ],
        b"",
        "--max-memory",
    );
    assert!(
        e.contains("4096 altitudes") && e.contains("PB") && e.contains("8.6 GB"),
        "{e}"
    );
    let m = write_model(&d);
    fails(
        &[
            "render",
            &s(&m),
            "-q",
            "--max-memory",
            "1G",
            "--width",
            "16384",
            "--height",
            "16384",
            "-o",
            &s(&d.join("big.png")),
        ],
        b"",
        "16384x16384 render",
    );
    fails(
        &["render", &s(&m), "--max-memory", "lots", "-o", "x.png"],
        b"",
        "--max-memory",
    );
    assert!(t.elapsed().as_secs() < 10, "{:?}", t.elapsed());
    assert_eq!(names(&d), vec!["m.skysvd"]);
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn huge_offgrid_checks_are_refused_up_front() {
    let d = scratch("offgrid");
    let t = d.join("t.skytable");
    table().save(&t).unwrap();
    let m = write_model(&d);
    let out = d.join("out.skysvd");
    // Was: a capacity-overflow panic (exit 101) in eval, and for compress an abort after
    // writing its output.
    let e = fails(
        &[
            "eval",
            "-q",
            &s(&t),
            &s(&m),
            "--offgrid-directions",
            "18446744073709551615",
        ],
        b"",
        "--offgrid-directions 18446744073709551615",
    );
    assert!(e.contains("over the limit of 1e7"), "{e}");
    fails(
        &[
            "compress",
            "-q",
            &s(&t),
            "-o",
            &s(&out),
            "--offgrid-skies",
            "4294967295",
        ],
        b"",
        "--offgrid-skies 4294967295",
    );
    // Column groups that do not cover the map's rows in order, or are not rows at all.
    for (groups, needle) in [
        ("0-3,5-7", "must start at row 4"),
        ("0-3", "not at the last row"),
        ("0-99", "below row"),
        ("rows", "is not FIRST-LAST"),
        ("0-x", "'x' is not a row number"),
    ] {
        let args = [
            "compress",
            "-q",
            &s(&t),
            "-o",
            &s(&out),
            "--column-groups",
            groups,
        ];
        fails(&args, b"", needle);
    }
    assert!(!out.exists(), "a refused compression writes nothing");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn endless_and_unbounded_inputs_are_read_in_bounded_memory() {
    let d = scratch("endless");
    // No newline for ever (/dev/zero): refused at the line-length limit.
    let zeros = vec![0u8; 1 << 20];
    fails(&["query", "-q"], &zeros, "longer than 4096 bytes");
    if Path::new("/dev/zero").exists() {
        fails(&["query", "-q", "/dev/zero"], b"", "longer than 4096 bytes");
        fails(
            &["query", "-q", "--atmosphere", "/dev/zero"],
            HEADER.as_bytes(),
            "larger than 4194304 bytes",
        );
    }
    // An endless stdin: answers come out while the input is still open (streaming).
    let m = write_model(&d);
    let mut child = bin()
        .args(["query", "--model", &s(&m)])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let mut stdout = child.stdout.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    let reader = std::thread::spawn(move || {
        let mut first = vec![0u8; 4096];
        std::io::Read::read_exact(&mut stdout, &mut first).unwrap();
        tx.send(first).unwrap();
        // Keep draining, so the child never writes into a closed pipe.
        std::io::copy(&mut stdout, &mut std::io::sink()).unwrap();
    });
    stdin.write_all(HEADER.as_bytes()).unwrap();
    let row = "1000,20,45,10\n".repeat(1000);
    let start = std::time::Instant::now();
    let first = loop {
        if let Ok(first) = rx.try_recv() {
            break first;
        }
        assert!(
            start.elapsed().as_secs() < 60,
            "no output while the input streams"
        );
        stdin.write_all(row.as_bytes()).unwrap();
        std::thread::sleep(std::time::Duration::from_millis(5));
    };
    let first = String::from_utf8(first).unwrap();
    assert!(first.starts_with(HEADER.trim_end()), "{first}");
    assert!(first.contains("\n1000,20,45,10,"), "{first}");
    drop(stdin);
    assert!(child.wait().unwrap().success());
    reader.join().unwrap();
    std::fs::remove_dir_all(&d).unwrap();
}

/// A table's embedded atmosphere is validated and hash-checked when the table is read, so a
/// hostile table cannot make eval or compress solve something the limits refuse.
#[test]
fn hostile_embedded_atmospheres_are_refused() {
    let d = scratch("hostile");
    let m = write_model(&d);
    let save_raw = |t: &SkyTable, name: &str| {
        let p = d.join(name);
        std::fs::write(&p, t.to_bytes()).unwrap();
        s(&p)
    };
    // Out of its bounds (hash fixed to match): refused by the TOML's own checks.
    let mut c = rayleigh();
    c.sampling.source_radii = 1_000_000;
    let mut t = table();
    t.atmosphere_toml = c.to_toml();
    t.atmosphere_hash = c.hash();
    let bad = save_raw(&t, "bounds.skytable");
    fails(
        &["compress", "-q", &bad, "-o", &s(&d.join("o"))],
        b"",
        "sampling.source_radii",
    );
    // Within each bound but over the memory budget: refused before the solve.
    let mut c = rayleigh();
    c.sampling.source_radii = 256;
    c.sampling.source_sun_cosines = 256;
    c.sampling.source_view_cosines = 256;
    c.sampling.source_azimuths = 256;
    let mut t = table();
    t.atmosphere_toml = c.to_toml();
    t.atmosphere_hash = c.hash();
    t.atmosphere_name = c.name.clone();
    let big = save_raw(&t, "budget.skytable");
    fails(
        &[
            "compress",
            "-q",
            "--max-memory",
            "4G",
            &big,
            "-o",
            &s(&d.join("o")),
        ],
        b"",
        "--max-memory",
    );
    fails(
        &["eval", "-q", "--max-memory", "4G", &big, &s(&m)],
        b"",
        "--max-memory",
    );
    // Altered without fixing the hash.
    let mut t = table();
    t.atmosphere_toml = t.atmosphere_toml.replace("6420000", "6430000");
    let altered = save_raw(&t, "altered.skytable");
    fails(
        &["compress", "-q", &altered, "-o", &s(&d.join("o"))],
        b"",
        "does not match atmosphere.hash",
    );
    assert!(!d.join("o").exists());
    std::fs::remove_dir_all(&d).unwrap();
}

#[cfg(unix)]
#[test]
fn a_closed_stdout_ends_quietly() {
    use std::os::unix::process::ExitStatusExt;
    let d = scratch("pipe");
    let m = write_model(&d);
    let mut child = bin()
        .args(["query", "--model", &s(&m)])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let mut stdin = child.stdin.take().unwrap();
    let rows = format!("{HEADER}{}", "0,30,0,10\n".repeat(20_000));
    let _ = stdin.write_all(rows.as_bytes());
    drop(stdin);
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(out.status.signal(), Some(13), "{err}");
    std::fs::remove_dir_all(&d).unwrap();
}

// ---------------------------------------------------------------------------------------------
// Readers accept only what the writers produce
// ---------------------------------------------------------------------------------------------

fn header_range(bytes: &[u8]) -> std::ops::Range<usize> {
    let h = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    16..16 + h
}

fn fix_crc(bytes: &mut [u8]) {
    let n = bytes.len() - 4;
    let crc = crc32fast_hash(&bytes[..n]);
    bytes[n..].copy_from_slice(&crc.to_le_bytes());
}

/// CRC-32 (IEEE), bitwise: what the container's checksum is (kept here so the test does not
/// depend on the reader's own code).
fn crc32fast_hash(data: &[u8]) -> u32 {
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

/// Rewrites the JSON header in place (padded to its old length) and fixes the checksum: a
/// mutant that passes every integrity check, as a hostile file would.
fn patch_header(bytes: &[u8], edit: impl FnOnce(&mut serde_json::Value)) -> Vec<u8> {
    let mut out = bytes.to_vec();
    let range = header_range(bytes);
    let mut header: serde_json::Value =
        serde_json::from_str(std::str::from_utf8(&bytes[range.clone()]).unwrap()).unwrap();
    edit(&mut header);
    // Room for longer numbers: the readers ignore this descriptive string.
    header["radiance_unit"] = "".into();
    let mut text = serde_json::to_string(&header).unwrap();
    assert!(text.len() <= range.len(), "patched header must fit");
    while text.len() < range.len() {
        text.push(' ');
    }
    out[range].copy_from_slice(text.as_bytes());
    fix_crc(&mut out);
    out
}

fn block_offset(bytes: &[u8], name: &str) -> usize {
    let header: serde_json::Value =
        serde_json::from_str(std::str::from_utf8(&bytes[header_range(bytes)]).unwrap()).unwrap();
    header["blocks"][name]["offset"].as_u64().unwrap() as usize
}

#[track_caller]
fn model_refused(bytes: Vec<u8>, needle: &str) {
    let e = SkyModel::from_bytes("mutant.skysvd", bytes)
        .err()
        .unwrap_or_else(|| panic!("a mutant ({needle}) was accepted"))
        .to_string();
    assert!(
        e.contains("mutant.skysvd") && e.contains(needle),
        "{e} should mention {needle}"
    );
}

#[test]
fn model_reader_refuses_layouts_the_writer_cannot_make() {
    let good = model_bytes(Precision::Q8);
    SkyModel::from_bytes("good", good.clone()).unwrap();
    // Header length not a multiple of 16 (checksum fixed).
    let mut b = good.clone();
    let h = u32::from_le_bytes(b[12..16].try_into().unwrap());
    b[12..16].copy_from_slice(&(h - 1).to_le_bytes());
    fix_crc(&mut b);
    model_refused(b, "multiple of 16");
    // A block at offset 0 (inside the magic and header).
    model_refused(
        patch_header(&good, |h| h["blocks"]["t"]["offset"] = 0.into()),
        "16-byte boundary after the header",
    );
    // Two blocks on the same bytes.
    let s_offset = block_offset(&good, "s");
    model_refused(
        patch_header(&good, |h| h["blocks"]["t"]["offset"] = s_offset.into()),
        "overlaps",
    );
    // A block running past the end, and one whose end overflows.
    model_refused(
        patch_header(&good, |h| h["blocks"]["t"]["offset"] = (1u64 << 40).into()),
        "truncated",
    );
    model_refused(
        patch_header(&good, |h| h["blocks"]["t"]["bytes"] = u64::MAX.into()),
        "ends beyond any file",
    );
}

#[test]
fn model_reader_refuses_values_whose_reconstruction_is_not_finite() {
    let good = model_bytes(Precision::Q8);
    // One q8 factor parameter of 1e38 (finite, checksum fixed): was NaN everywhere.
    let mut b = good.clone();
    let q = block_offset(&good, "q8_codes");
    b[q + 4..q + 8].copy_from_slice(&1e38f32.to_le_bytes());
    fix_crc(&mut b);
    model_refused(b, "reconstruction would overflow");
    // A huge row scale.
    let mut b = good.clone();
    let r = block_offset(&good, "row_scale");
    b[r..r + 4].copy_from_slice(&1e38f32.to_le_bytes());
    fix_crc(&mut b);
    model_refused(b, "can reconstruct radiance up to");
    // Sun constants: negative or 1e308 irradiance (a black or infinite sun), a vanishing disc.
    for toa in [-1.0, 1e308] {
        model_refused(
            patch_header(&good, |h| h["sun"]["toa_irradiance_rgb"][0] = toa.into()),
            "toa_irradiance_rgb",
        );
    }
    model_refused(
        patch_header(&good, |h| h["sun"]["angular_radius_rad"] = 1e-300.into()),
        "angular_radius_rad",
    );
    // Viewpoints beyond the highest (1000 km; above the atmosphere's top is allowed), a top
    // below the ground.
    model_refused(
        patch_header(&good, |h| h["altitude"]["max_m"] = 2.0e6.into()),
        "highest viewpoint",
    );
    SkyModel::from_bytes(
        "reach",
        patch_header(&good, |h| h["altitude"]["max_m"] = 1.0e5.into()),
    )
    .unwrap();
    model_refused(
        patch_header(&good, |h| h["planet"]["top_radius_m"] = 6.0e6.into()),
        "top is not above the ground",
    );
    // A transmittance above 1.
    let mut m = model(Precision::F32);
    m.sun_transmittance[0] = 3.0;
    model_refused(m.to_bytes(), "sun_transmittance");
    // Every precision the writer makes is still read.
    for p in [Precision::F32, Precision::F16, Precision::Q8] {
        SkyModel::from_bytes("good", model_bytes(p)).unwrap();
    }
}

#[test]
fn table_reader_names_bad_irradiance_and_ranges() {
    let good = table().to_bytes();
    SkyTable::from_bytes("good", good.clone()).unwrap();
    let e = SkyTable::from_bytes(
        "t.skytable",
        patch_header(&good, |h| h["toa_irradiance"][0] = serde_json::Value::Null),
    )
    .err()
    .unwrap()
    .to_string();
    assert!(
        e.contains("toa_irradiance[0] = null is not a number"),
        "{e}"
    );
    let mut t = table();
    t.sun_transmittance[2] = -0.5;
    let e = SkyTable::from_bytes("t", t.to_bytes())
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("sun_transmittance"), "{e}");
    // The writer refuses what the reader would refuse.
    let d = scratch("table-write");
    let mut t = table();
    t.toa_irradiance[1] = f64::INFINITY;
    let e = t.save(&d.join("t.skytable")).unwrap_err().to_string();
    assert!(e.contains("nothing written"), "{e}");
    t.toa_irradiance[1] = 1.0;
    t.radiance[7] = f32::NAN;
    assert!(t.save(&d.join("t.skytable")).is_err());
    assert!(names(&d).is_empty());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn table_reader_checks_its_offgrid_reference() {
    use skysvd::eval::{OffGridReference, SkySample, SkySamples};
    let mut t = table();
    let sample = SkySample {
        altitude_m: 10.0,
        sun_elevation_rad: 0.2,
        azimuth_rad: 1.0,
        elevation_rad: 0.1,
        radiance: [0.1, 0.2, 0.3],
    };
    t.offgrid = Some(OffGridReference {
        sky: SkySamples {
            skies: 2,
            directions: 2,
            samples: vec![sample; 4],
        },
        segments: None,
    });
    let good = t.to_bytes();
    assert_eq!(SkyTable::from_bytes("good", good.clone()).unwrap(), t);
    let refused = |bytes: Vec<u8>, needle: &str| {
        let e = SkyTable::from_bytes("t.skytable", bytes)
            .err()
            .unwrap_or_else(|| panic!("a mutant ({needle}) was accepted"))
            .to_string();
        assert!(e.contains(needle), "{e} should mention {needle}");
    };
    // Counts the block does not hold, absurd counts, segments without an aerial perspective.
    refused(
        patch_header(&good, |h| h["offgrid"]["skies"] = 3.into()),
        "offgrid_sky",
    );
    refused(
        patch_header(&good, |h| h["offgrid"]["skies"] = 1_000_000_000.into()),
        "off-grid",
    );
    refused(
        patch_header(&good, |h| h["offgrid"]["directions"] = (-2).into()),
        "offgrid.directions = -2 is not a count",
    );
    refused(
        patch_header(&good, |h| h["offgrid"]["segments_per_sky"] = 2.into()),
        "without an aerial perspective",
    );
    // A non-finite sample: refused by the reader, and the writer writes nothing.
    let mut nan = t.clone();
    nan.offgrid.as_mut().unwrap().sky.samples[3].radiance[1] = f64::NAN;
    refused(nan.to_bytes(), "non-finite");
    let d = scratch("offgrid-write");
    let e = nan.save(&d.join("t.skytable")).unwrap_err().to_string();
    assert!(e.contains("nothing written"), "{e}");
    assert!(names(&d).is_empty());
    std::fs::remove_dir_all(&d).unwrap();
}

// ---------------------------------------------------------------------------------------------
// No silent garbage
// ---------------------------------------------------------------------------------------------

#[test]
fn absurd_solar_irradiance_is_refused_at_parse_time() {
    let d = scratch("solar");
    let mut c = rayleigh();
    c.solar_irradiance = skysvd::atmosphere::SolarIrradiance::Constant(1e308);
    let hot = write_toml(&d, "hot.toml", &c);
    let row = format!("{HEADER}0,30,0,10\n");
    // Was: NaN,NaN,NaN,inf from query, an all-NaN EXR, an unreadable table (exit 0).
    let e = fails(
        &["query", "-q", "--atmosphere", &hot],
        row.as_bytes(),
        "solar_irradiance",
    );
    assert!(e.contains("got 1e308") && e.contains("(0, 1000]"), "{e}");
    fails(
        &[
            "render",
            "--reference",
            &hot,
            "-q",
            "--width",
            "8",
            "--height",
            "4",
            "-o",
            &s(&d.join("r.exr")),
        ],
        b"",
        "solar_irradiance",
    );
    fails(
        &[
            "bake",
            "-q",
            "--atmosphere",
            &hot,
            "-o",
            &s(&d.join("t.skytable")),
        ],
        b"",
        "solar_irradiance",
    );
    assert_eq!(names(&d), vec!["hot.toml"]);
    std::fs::remove_dir_all(&d).unwrap();
}

/// `--yaw 1e308` and `--sun-azimuth 1e308` are bearings like any other: the image equals the
/// one of the folded bearing (was an all-NaN EXR / black PNG).
#[test]
fn huge_bearings_render_as_their_folded_direction() {
    let d = scratch("bearing");
    let m = write_model(&d);
    let folded = format!("{:?}", 1e308f64.rem_euclid(360.0));
    let render = |yaw: &str, sun_az: &str, out: &str| {
        succeeds(
            &[
                "render",
                &s(&m),
                "-q",
                "--width",
                "32",
                "--height",
                "16",
                "--yaw",
                yaw,
                "--sun-azimuth",
                sun_az,
                "--sun-elevation",
                "5",
                "--pitch",
                "3",
                "-o",
                out,
            ],
            b"",
        );
        std::fs::read(out).unwrap()
    };
    for ext in ["png", "exr"] {
        let huge = render("1e308", "-1e308", &s(&d.join(format!("huge.{ext}"))));
        let neg = format!("{:?}", (-1e308f64).rem_euclid(360.0));
        let small = render(&folded, &neg, &s(&d.join(format!("small.{ext}"))));
        assert!(
            huge == small,
            "{ext}: a 1e308 bearing differs from its folded value"
        );
    }
    // The PNG is not black.
    let png = image_pixels(&d.join("huge.png"));
    assert!(png.iter().any(|v| *v > 20), "black image");
    fails(
        &[
            "render",
            &s(&m),
            "-q",
            "--yaw",
            "inf",
            "-o",
            &s(&d.join("x.png")),
        ],
        b"",
        "--yaw",
    );
    fails(
        &[
            "render",
            &s(&m),
            "-q",
            "--exposure",
            "-1e308",
            "-o",
            &s(&d.join("x.png")),
        ],
        b"",
        "-60..=60",
    );
    // query folds view bearings the same way.
    let out = succeeds(
        &["query", "--model", &s(&m)],
        format!("{HEADER}100,10,1e308,5\n100,10,{folded},5\n").as_bytes(),
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let rows: Vec<Vec<&str>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows[0][4..], rows[1][4..], "{text}");
    assert!(!text.contains("NaN") && !text.contains("inf"), "{text}");
    std::fs::remove_dir_all(&d).unwrap();
}

fn image_pixels(path: &Path) -> Vec<u8> {
    image::open(path).unwrap().to_rgb8().into_raw()
}

// ---------------------------------------------------------------------------------------------
// Messages
// ---------------------------------------------------------------------------------------------

#[test]
fn messages_print_numbers_readably() {
    let d = scratch("messages");
    let row = |r: &str| format!("{HEADER}{r}\n");
    // -20.0001 was reported as "-20.000° is outside -20°..=90°".
    let e = fails(
        &["query", "-q"],
        row("0,-20.0001,0,10").as_bytes(),
        "sun elevation",
    );
    assert!(e.contains("-20.0001° is outside -20°..=90°"), "{e}");
    // 1e308 was printed with 300 digits.
    let mut c = rayleigh();
    c.top_radius_m = 1e308;
    let tall = write_toml(&d, "tall.toml", &c);
    let e = fails(
        &["query", "-q", "--atmosphere", &tall],
        row("0,30,0,10").as_bytes(),
        "top_radius_m",
    );
    assert!(e.contains("1e308") && e.len() < 300, "{e}");
    let e = fails(
        &["query", "-q"],
        row("1e308,30,0,10").as_bytes(),
        "altitude",
    );
    assert!(e.contains("1e308 m is outside"), "{e}");
    // inf was reported as "must not be negative".
    let mut c = rayleigh();
    c.constituents[0].scattering_per_m = skysvd::atmosphere::SpectralValue::PowerLaw {
        coefficient: 1e-5,
        exponent: 1e308,
    };
    write_toml(&d, "inf.toml", &c);
    let e = fails(
        &["query", "-q", "--atmosphere", &s(&d.join("inf.toml"))],
        row("0,30,0,10").as_bytes(),
        "scattering_per_m",
    );
    assert!(
        e.contains("is infinite at") && !e.contains("negative"),
        "{e}"
    );
    // A UTF-8 byte-order mark before the header is accepted.
    let m = write_model(&d);
    let out = succeeds(
        &["query", "--model", &s(&m)],
        format!("\u{feff}{}", row("0,30,0,10")).as_bytes(),
    );
    assert_eq!(String::from_utf8(out.stdout).unwrap().lines().count(), 2);
    // Flags with absurd numbers: short messages naming the value.
    for (args, needle) in [
        (
            vec!["bake", "-q", "--altitude-max", "1e308", "-o", "x"],
            "--altitude-max 1e308",
        ),
        (
            vec![
                "render",
                "m",
                "-q",
                "--sun-elevation",
                "1e308",
                "-o",
                "x.png",
            ],
            "--sun-elevation 1e308",
        ),
        (
            vec!["render", "m", "-q", "--fov", "1e308", "-o", "x.png"],
            "--fov 1e308",
        ),
        (
            vec!["compress", "t", "--max-error", "1e308/1e-308"],
            "got infinity",
        ),
    ] {
        let e = fails(&args, b"", needle);
        assert!(e.len() < 200, "{e}");
    }
    // Usage errors exit 2 (as documented in docs/cli.md); every other error exits 1.
    let out = run(&["query", "--no-such-flag"], b"");
    assert_eq!(out.status.code(), Some(2));
    std::fs::remove_dir_all(&d).unwrap();
}
