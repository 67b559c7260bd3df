//! The C API end to end: the header against lib.rs, struct layouts as a C compiler sees them,
//! the examples compiled with `cc -std=c99 -Wall -Wextra -Werror` against include/skysvd.h and
//! the freshly built libskysvd.so, the conformance checker on vectors of a synthetic model
//! (always) and of the test model (SKYSVD_TEST_MODEL / SKYSVD_TEST_VECTORS, set by
//! scripts/test.sh), the error cases in C, and the same entry points called from Rust.

use skysvd::*;
use skysvd_runtime::aerial::{
    xyz_to_rgb_transmittance, AerialAxes, AerialModel, TransmittanceAxes, TransmittanceModel,
};
use skysvd_runtime::axes::TableAxes;
use skysvd_runtime::conditions::{ConditionAxis, ConditionGrid, Conditions};
use skysvd_runtime::model::{FactorGroup, Precision, Transform};
use skysvd_runtime::render::{self, DisplayCurve, Kernel};
use skysvd_runtime::sun::SunDisc;
use skysvd_runtime::SkyModel;
use std::ffi::{CStr, CString};
use std::path::{Path, PathBuf};
use std::process::Command;

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// An aerial perspective for [`synthetic_model_bytes`]'s axes: smooth factors (not physical
/// ones: the runtime's rules, clamping and monotone nodes, make any of them a valid volume).
fn synthetic_aerial(sky: &TableAxes) -> AerialModel {
    let axes = AerialAxes {
        azimuth_count: 4,
        elevation_count: 6,
        distance_count: 5,
    };
    let (terms, cols, rows) = (2, axes.columns(), sky.rows());
    AerialModel {
        axes,
        terms,
        s: (0..rows * terms)
            .map(|i| 0.6 + 0.2 * (i % terms) as f32 + 0.01 * (i / terms) as f32)
            .collect(),
        t: (0..terms * cols)
            .map(|i| 0.4 + 0.3 * (i as f32 * 0.37).sin())
            .collect(),
        quantisers: vec![],
        column_scale: (0..cols)
            .map(|i| 0.5 + 0.4 * ((i / 3) % 4) as f32 / 3.0)
            .collect(),
        transform: Transform::Gamma,
        transmittance: {
            let axes = TransmittanceAxes {
                altitude_count: 3,
                row_count: 6,
                distance_count: 5,
            };
            TransmittanceModel {
                axes,
                xyz_to_rgb: xyz_to_rgb_transmittance([0.95, 1.0, 1.05]),
                depth: (0..axes.shape().iter().product())
                    .map(|i| 0.05 * (i % 12) as f32)
                    .collect(),
            }
        },
        sky_sh: (0..rows * 27)
            .map(|i| {
                if i % 27 < 3 {
                    4.0
                } else {
                    0.3 * (i as f32).sin()
                }
            })
            .collect(),
    }
}

/// A small model with structure in every axis (values from smooth functions of the indices),
/// as a file's bytes, with or without an aerial perspective: the C API and the runtime are
/// compared on it without a baked table.
fn synthetic_model_bytes(variant: f32, terms: usize, aerial: bool) -> Vec<u8> {
    let axes = TableAxes {
        altitude_count: 3,
        altitude_min_m: 0.0,
        altitude_max_m: 20e3,
        sun_elevation_count: 5,
        sun_elevation_min_rad: -0.2,
        sun_elevation_max_rad: std::f64::consts::FRAC_PI_2,
        azimuth_count: 8,
        elevation_count: 8,
        bottom_radius_m: 6360e3,
    };
    let (rows, directions) = (axes.rows(), axes.directions());
    let s = (0..rows * terms)
        .map(|i| 1.0 + 0.1 * (i % terms) as f32 + 0.05 * (i / terms) as f32 + variant)
        .collect();
    let t = (0..terms * directions * 3)
        .map(|i| 0.5 + 0.3 * (i as f32 * 0.7).sin())
        .collect();
    SkyModel {
        axes,
        top_radius_m: 6420e3,
        precision: Precision::F32,
        transform: Transform::Gamma,
        atmosphere_name: "synthetic".into(),
        atmosphere_hash: 0x5ca1ab1e,
        conditions: Default::default(),
        condition_grid: Default::default(),
        row_scale: (0..rows).map(|i| 1.0 + 0.1 * i as f32).collect(),
        groups: vec![FactorGroup::whole_map(&axes, terms, s, t)],
        column_scale: (0..directions * 3)
            .map(|i| 1.0 + 0.01 * (i % 7) as f32)
            .collect(),
        sun_transmittance: (0..rows * 3)
            .map(|i| (0.3 + 0.04 * i as f32).min(1.0))
            .collect(),
        toa_irradiance_rgb: [520.0, 480.0, 430.0],
        sun: SunDisc::default(),
        aerial: aerial.then(|| synthetic_aerial(&axes)),
        codec: Default::default(),
    }
    .to_bytes()
}

/// A scratch directory of this test binary's run.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("skysvd-c")
        .join(name);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The directory holding the libskysvd.so built with this test: cargo writes the cdylib of
/// the package under test next to the test binary (target/<profile>/deps); a plain
/// `cargo build` puts it one level up.
fn library_dir() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let deps = exe.parent().unwrap();
    for dir in [deps, deps.parent().unwrap()] {
        if dir.join("libskysvd.so").is_file() {
            return dir.to_path_buf();
        }
    }
    panic!(
        "libskysvd.so is neither in {} nor its parent: build it with cargo build --release -p skysvd-c",
        deps.display()
    );
}

/// Compiles C sources against include/ and libskysvd.so (rpath set), warnings as errors.
fn compile(sources: &[PathBuf], output: &Path) {
    let lib = library_dir();
    let result = Command::new("cc")
        .args(["-std=c99", "-Wall", "-Wextra", "-Werror", "-O2"])
        .arg("-I")
        .arg(repo_root().join("include"))
        .args(sources)
        .arg("-o")
        .arg(output)
        .arg("-L")
        .arg(&lib)
        .arg(format!("-Wl,-rpath,{}", lib.display()))
        .args(["-lskysvd", "-lm"])
        .output()
        .expect("cannot run cc (a C compiler is needed by this test)");
    assert!(
        result.status.success(),
        "cc failed on {sources:?}:\n{}",
        String::from_utf8_lossy(&result.stderr)
    );
}

/// Runs a program: (exit success, stdout, stderr).
fn run(program: &Path, args: &[&Path]) -> (bool, String, String) {
    let out = Command::new(program).args(args).output().unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn example(name: &str) -> PathBuf {
    repo_root().join("examples/c").join(name)
}

/// The names and parameter counts of the `extern "C"` functions of lib.rs.
fn rust_functions() -> Vec<(String, usize)> {
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("src/lib.rs")).unwrap();
    let mut out = vec![];
    for (at, _) in text.match_indices("extern \"C\" fn ") {
        let rest = &text[at + "extern \"C\" fn ".len()..];
        let open = rest.find('(').unwrap();
        let name = rest[..open].trim().to_string();
        let close = open + rest[open..].find(')').unwrap();
        out.push((name, parameter_count(&rest[open + 1..close])));
    }
    out
}

fn parameter_count(list: &str) -> usize {
    let list = list.trim().trim_end_matches(',').trim();
    if list.is_empty() || list == "void" {
        0
    } else {
        list.split(',').count()
    }
}

fn header() -> String {
    std::fs::read_to_string(repo_root().join("include/skysvd.h")).unwrap()
}

#[test]
fn header_declares_every_function_with_its_parameters() {
    let functions = rust_functions();
    assert!(functions.len() >= 20, "found only {functions:?}");
    // Comments removed, then one declaration per function name.
    let h = header();
    let code: String = h
        .split("/*")
        .enumerate()
        .map(|(i, part)| {
            if i == 0 {
                part
            } else {
                part.split_once("*/").map_or("", |(_, after)| after)
            }
        })
        .collect();
    for (name, count) in &functions {
        let needle = format!(" {name}(");
        let at = code
            .find(&needle)
            .or_else(|| code.find(&format!("*{name}(")))
            .unwrap_or_else(|| panic!("include/skysvd.h does not declare {name}"));
        let rest = &code[at + needle.len()..];
        let params = &rest[..rest.find(')').unwrap()];
        assert_eq!(
            parameter_count(params),
            *count,
            "{name}: {count} parameters in lib.rs, header has ({params})"
        );
    }
    // Nothing declared that the library lacks.
    for word in code.split(|c: char| !(c.is_alphanumeric() || c == '_')) {
        if word.starts_with("skysvd_")
            && code.contains(&format!("{word}("))
            && !word.ends_with("_t")
        {
            assert!(
                functions.iter().any(|(n, _)| n == word),
                "the header declares {word}, lib.rs has no such function"
            );
        }
    }
}

#[test]
fn header_constants_match_the_library() {
    let h = header();
    let defines: Vec<(&str, i64)> = h
        .lines()
        .filter_map(|l| l.strip_prefix("#define SKYSVD_"))
        .filter_map(|l| {
            let (name, value) = l.split_once(' ')?;
            Some((name, value.trim().parse().ok()?))
        })
        .collect();
    let expected: [(&str, i64); 11] = [
        ("OK", SKYSVD_OK.into()),
        ("ERROR_NULL", SKYSVD_ERROR_NULL.into()),
        ("ERROR_INVALID", SKYSVD_ERROR_INVALID.into()),
        ("ERROR_IO", SKYSVD_ERROR_IO.into()),
        ("ERROR_FORMAT", SKYSVD_ERROR_FORMAT.into()),
        (
            "ERROR_BUFFER_TOO_SMALL",
            SKYSVD_ERROR_BUFFER_TOO_SMALL.into(),
        ),
        ("ERROR_PANIC", SKYSVD_ERROR_PANIC.into()),
        ("ERROR_NO_AERIAL", SKYSVD_ERROR_NO_AERIAL.into()),
        (
            "PROJECTION_PERSPECTIVE",
            SKYSVD_PROJECTION_PERSPECTIVE.into(),
        ),
        ("PROJECTION_FISHEYE", SKYSVD_PROJECTION_FISHEYE.into()),
        ("PROJECTION_EQUIRECT", SKYSVD_PROJECTION_EQUIRECT.into()),
    ];
    let mut sorted_defines = defines.clone();
    sorted_defines.sort();
    let mut sorted_expected = expected.to_vec();
    sorted_expected.sort();
    assert_eq!(sorted_defines, sorted_expected);
    // Every `pub const SKYSVD_` of lib.rs is in the list above.
    let lib =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("src/lib.rs")).unwrap();
    assert_eq!(lib.matches("pub const SKYSVD_").count(), expected.len());
}

/// The fields of the `#[repr(C)]` structs of lib.rs, in order.
fn rust_struct_fields(name: &str) -> Vec<String> {
    let lib =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("src/lib.rs")).unwrap();
    let start = lib
        .find(&format!("pub struct {name} {{"))
        .unwrap_or_else(|| panic!("no struct {name}"));
    let body = &lib[start..start + lib[start..].find("\n}").unwrap()];
    body.lines()
        .filter_map(|l| l.trim().strip_prefix("pub "))
        .filter_map(|l| l.split_once(':').map(|(f, _)| f.trim().to_string()))
        .collect()
}

#[test]
fn struct_layouts_match_what_a_c_compiler_sees() {
    use std::mem::{offset_of, size_of};
    macro_rules! layout {
        ($t:ty; $($f:ident),*) => {
            (stringify!($t), size_of::<$t>(), vec![$((stringify!($f), offset_of!($t, $f))),*])
        };
    }
    let structs = [
        layout!(skysvd_model_info_t; terms, altitude_count, altitude_min_m, altitude_max_m,
            sun_elevation_count, sun_elevation_min_rad, sun_elevation_max_rad, azimuth_count,
            elevation_count, bottom_radius_m, top_radius_m, sun_angular_radius_rad,
            limb_darkening_u, toa_irradiance_rgb, aerial_terms, aerial_azimuth_count,
            aerial_elevation_count, aerial_distance_count),
        layout!(skysvd_camera_t; yaw_rad, pitch_rad, fov_rad, projection, width, height),
        layout!(skysvd_scene_t; altitude_m, sun_elevation_rad, sun_azimuth_rad, draw_sun),
    ];
    let mut c = String::from(
        "#include <stddef.h>\n#include <stdio.h>\n#include \"skysvd.h\"\nint main(void) {\n",
    );
    let mut expected = String::new();
    for (name, size, fields) in &structs {
        let listed: Vec<&str> = fields.iter().map(|f| f.0).collect();
        assert_eq!(
            rust_struct_fields(name),
            listed,
            "this test's list of {name}'s fields is out of date"
        );
        c += &format!("    printf(\"{name} %zu\\n\", sizeof({name}));\n");
        expected += &format!("{name} {size}\n");
        for (field, offset) in fields {
            c += &format!("    printf(\"{name}.{field} %zu\\n\", offsetof({name}, {field}));\n");
            expected += &format!("{name}.{field} {offset}\n");
        }
    }
    c += "    return 0;\n}\n";
    let dir = scratch("layout");
    std::fs::write(dir.join("layout.c"), c).unwrap();
    compile(&[dir.join("layout.c")], &dir.join("layout"));
    let (ok, stdout, stderr) = run(&dir.join("layout"), &[]);
    assert!(ok, "{stderr}");
    assert_eq!(stdout, expected);
}

/// Writes the synthetic model and its conformance vectors; returns (model, vectors).
fn synthetic_files(dir: &Path, variant: f32, terms: usize, aerial: bool) -> (PathBuf, PathBuf) {
    let bytes = synthetic_model_bytes(variant, terms, aerial);
    let model = SkyModel::from_bytes("synthetic", bytes.clone()).unwrap();
    let name = format!(
        "synthetic{variant}-{terms}{}",
        if aerial { "-ap" } else { "" }
    );
    let (model_path, vectors_path) = (
        dir.join(format!("{name}.skysvd")),
        dir.join(format!("{name}.conformance")),
    );
    std::fs::write(&model_path, &bytes).unwrap();
    std::fs::write(
        &vectors_path,
        skysvd_runtime::conformance::vectors(&model, &bytes),
    )
    .unwrap();
    (model_path, vectors_path)
}

/// Checks written by the conformance example for a vectors file: the model line, the load
/// comparison, every record but the header's three, and each radiance and aerial record once
/// more (batched).
fn expected_checks(vectors: &str) -> usize {
    let records = skysvd_runtime::conformance::parse(vectors);
    let probes = records
        .iter()
        .filter(|r| {
            !["skysvd-conformance", "model", "tolerance", "case"].contains(&r.kind.as_str())
        })
        .count();
    let batched = records
        .iter()
        .filter(|r| r.kind == "radiance" || r.kind == "aerial")
        .count();
    2 + probes + batched
}

/// Writes `records` as a conformance file `name` in `dir`.
fn write_records(
    dir: &Path,
    name: &str,
    records: &[skysvd_runtime::conformance::Record],
) -> PathBuf {
    let path = dir.join(name);
    let text: String = records.iter().map(|r| format!("{r}\n")).collect();
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn c_conformance_checker_passes_the_runtime_vectors_and_catches_differences() {
    let dir = scratch("conformance");
    let (model, vectors) = synthetic_files(&dir, 0.0, 2, true);
    let checker = dir.join("conformance");
    compile(&[example("conformance.c")], &checker);

    let (ok, stdout, stderr) = run(&checker, &[&model, &vectors]);
    let text = std::fs::read_to_string(&vectors).unwrap();
    let n = expected_checks(&text);
    assert!(ok, "{stdout}\n{stderr}");
    assert!(
        stdout.contains(&format!("{n} passed, 0 failed")),
        "expected {n} checks:\n{stdout}"
    );
    for needle in [
        "sky-map reconstruction: ",
        "aerial volume update: ",
        "aerial lookup: ",
    ] {
        assert!(stdout.contains(needle), "no '{needle}' in:\n{stdout}");
    }
    let records = skysvd_runtime::conformance::parse(&text);
    for kind in ["aerial", "surface"] {
        assert!(records.iter().any(|r| r.kind == kind), "no {kind} records");
    }

    // A model without an aerial perspective: its vectors have no aerial records, and pass.
    let (plain, plain_vectors) = synthetic_files(&dir, 0.0, 2, false);
    let plain_text = std::fs::read_to_string(&plain_vectors).unwrap();
    assert!(!plain_text.contains("\naerial ") && !plain_text.contains("\nsurface "));
    let (ok, stdout, stderr) = run(&checker, &[&plain, &plain_vectors]);
    let n_plain = expected_checks(&plain_text);
    assert!(ok, "{stdout}\n{stderr}");
    assert!(
        stdout.contains(&format!("{n_plain} passed, 0 failed")),
        "{stdout}"
    );
    assert!(!stdout.contains("aerial volume update"), "{stdout}");

    // One aerial in-scatter off: its one-off and batched checks fail; one surface value off:
    // its one check fails.
    for (kind, field, failures, message) in [
        ("aerial", 3, 2, "skysvd_aerial_perspective differs"),
        ("surface", 13, 1, "skysvd_surface_light differs"),
    ] {
        let mut tampered = records.clone();
        let r = tampered.iter_mut().find(|r| r.kind == kind).unwrap();
        r.fields[field] = format!("{}", r.number(field) * 2.0 + 1.0);
        let path = write_records(&dir, &format!("tampered-{kind}.conformance"), &tampered);
        let (ok, stdout, stderr) = run(&checker, &[&model, &path]);
        assert!(!ok, "a wrong {kind} value passed:\n{stdout}");
        assert!(
            stdout.contains(&format!("{} passed, {failures} failed", n - failures)),
            "{stdout}"
        );
        assert!(stderr.contains(message), "{stderr}");
    }
    // The aerial records of a model that has an aerial perspective are required …
    let stripped: Vec<_> = records
        .iter()
        .filter(|r| r.kind != "aerial" && r.kind != "surface")
        .cloned()
        .collect();
    let path = write_records(&dir, "stripped.conformance", &stripped);
    let (ok, stdout, stderr) = run(&checker, &[&model, &path]);
    assert!(
        !ok && stderr.contains("no aerial records"),
        "{stdout}\n{stderr}"
    );
    // … and refused for a model that has none.
    let mut plain_records = skysvd_runtime::conformance::parse(&plain_text);
    let at = plain_records.iter().position(|r| r.kind == "sh9").unwrap();
    let aerial = records.iter().find(|r| r.kind == "aerial").unwrap().clone();
    plain_records.insert(at + 1, aerial);
    let path = write_records(&dir, "plain-with-aerial.conformance", &plain_records);
    let (ok, _, stderr) = run(&checker, &[&plain, &path]);
    assert!(!ok && stderr.contains("no aerial perspective"), "{stderr}");

    // One radiance value off: both its checks (single and batched) fail.
    let mut tampered = records.clone();
    let first = tampered.iter_mut().find(|r| r.kind == "radiance").unwrap();
    first.fields[4] = format!("{}", first.number(4) * 2.0 + 1.0);
    let tampered_path = write_records(&dir, "tampered.conformance", &tampered);
    let (ok, stdout, stderr) = run(&checker, &[&model, &tampered_path]);
    assert!(!ok, "a wrong value passed:\n{stdout}");
    assert!(
        stdout.contains(&format!("{} passed, 2 failed", n - 2)),
        "{stdout}"
    );
    assert!(stderr.contains("skysvd_radiance differs"), "{stderr}");

    // An unknown record fails.
    let extra_path = dir.join("extra.conformance");
    std::fs::write(&extra_path, format!("{text}frobnicate 1 2 3\n")).unwrap();
    let (ok, _, stderr) = run(&checker, &[&model, &extra_path]);
    assert!(!ok && stderr.contains("unknown record"), "{stderr}");

    // Vectors of a model file of another size: refused before any check.
    let (bigger, _) = synthetic_files(&dir, 0.0, 3, true);
    let (ok, stdout, stderr) = run(&checker, &[&bigger, &vectors]);
    assert!(!ok, "{stdout}");
    assert!(stderr.contains("for another model file"), "{stderr}");
    // Of the same size and other values: the `model` line cannot tell (the CRC-32 of a whole
    // container, its own CRC included, is the same residue for every file), the records do.
    let (same_size, _) = synthetic_files(&dir, 0.25, 2, true);
    assert_eq!(
        std::fs::metadata(&same_size).unwrap().len(),
        std::fs::metadata(&model).unwrap().len()
    );
    let (ok, stdout, _) = run(&checker, &[&same_size, &vectors]);
    assert!(!ok && !stdout.contains(" 0 failed"), "{stdout}");
}

#[test]
fn c_conformance_on_the_test_model() {
    let (Some(model), Some(vectors)) = (
        std::env::var_os("SKYSVD_TEST_MODEL"),
        std::env::var_os("SKYSVD_TEST_VECTORS"),
    ) else {
        println!(
            "skipped: set SKYSVD_TEST_MODEL and SKYSVD_TEST_VECTORS (scripts/test.sh does) to check the C API against a real model's vectors"
        );
        return;
    };
    let (model, vectors) = (PathBuf::from(model), PathBuf::from(vectors));
    let dir = scratch("test-model");
    let checker = dir.join("conformance");
    compile(&[example("conformance.c")], &checker);
    let (ok, stdout, stderr) = run(&checker, &[&model, &vectors]);
    println!("{stdout}");
    assert!(ok, "{stdout}\n{stderr}");
    let n = expected_checks(&std::fs::read_to_string(&vectors).unwrap());
    assert!(
        stdout.contains(&format!("{n} passed, 0 failed")),
        "expected {n} checks:\n{stdout}"
    );
}

#[test]
fn c_example_prints_the_tour_and_writes_a_frame() {
    let dir = scratch("sky");
    let (model, _) = synthetic_files(&dir, 0.0, 2, true);
    let sky = dir.join("sky");
    compile(&[example("sky.c")], &sky);
    let ppm = dir.join("frame.ppm");
    let _ = std::fs::remove_file(&ppm);
    let (ok, stdout, stderr) = run(&sky, &[&model, &ppm]);
    assert!(ok, "{stdout}\n{stderr}");
    for needle in [
        "skysvd 0.1.0",
        "2 terms",
        "sky radiance, zenith",
        "sun disc centre radiance",
        "up-facing surface",
        "k=8",
        "L98",
        "terrain point 25 km away",
        "seen through the air",
        "wrote",
    ] {
        assert!(stdout.contains(needle), "no '{needle}' in:\n{stdout}");
    }
    let frame = std::fs::read(&ppm).unwrap();
    let head = b"P6\n320 180\n255\n";
    assert_eq!(&frame[..head.len()], head);
    assert_eq!(frame.len(), head.len() + 320 * 180 * 3);
    // A picture, not a constant.
    let pixels = &frame[head.len()..];
    assert!(pixels.iter().any(|&v| v != pixels[0]));
    // Without an aerial perspective the tour says so and goes on.
    let (plain, _) = synthetic_files(&dir, 0.0, 2, false);
    let (ok, stdout, stderr) = run(&sky, &[&plain]);
    assert!(ok, "{stdout}\n{stderr}");
    assert!(stdout.contains("no aerial perspective"), "{stdout}");
    assert!(!stdout.contains("seen through the air"), "{stdout}");
    // Usage and load errors exit non-zero with a message.
    let (ok, _, stderr) = run(&sky, &[]);
    assert!(!ok && stderr.contains("usage"), "{stderr}");
    let missing = dir.join("missing.skysvd");
    let (ok, _, stderr) = run(&sky, &[&missing]);
    assert!(!ok && stderr.contains("missing.skysvd"), "{stderr}");
}

#[test]
fn c_error_cases_fail_cleanly() {
    let dir = scratch("errors");
    let (model, _) = synthetic_files(&dir, 0.0, 2, true);
    let (plain, _) = synthetic_files(&dir, 0.0, 2, false);
    let bytes = std::fs::read(&model).unwrap();
    let truncated = dir.join("truncated.skysvd");
    std::fs::write(&truncated, &bytes[..bytes.len() - 100]).unwrap();
    let errors = dir.join("errors");
    compile(
        &[Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/c/errors.c")],
        &errors,
    );
    let missing = dir.join("no-such-model.skysvd");
    let (ok, stdout, stderr) = run(&errors, &[&model, &truncated, &missing, &plain]);
    assert!(ok, "{stdout}\n{stderr}");
    assert!(stdout.contains(" passed, 0 failed"), "{stdout}");
    assert!(!stdout.contains("FAIL"), "{stdout}");
}

// ---- The same entry points from Rust ----

struct Handle(*mut skysvd_model);
unsafe impl Send for Handle {}
unsafe impl Sync for Handle {}
impl Drop for Handle {
    fn drop(&mut self) {
        unsafe { skysvd_model_free(self.0) }
    }
}

fn load(bytes: &[u8]) -> Handle {
    let m = unsafe { skysvd_model_load_bytes(bytes.as_ptr(), bytes.len()) };
    assert!(!m.is_null(), "{}", last_error());
    Handle(m)
}

fn last_error() -> String {
    unsafe { CStr::from_ptr(skysvd_last_error()) }
        .to_string_lossy()
        .into_owned()
}

#[test]
fn rust_calls_match_the_runtime() {
    let bytes = synthetic_model_bytes(0.0, 2, true);
    let runtime = SkyModel::from_bytes("synthetic", bytes.clone()).unwrap();
    let m = load(&bytes);
    let mut info = skysvd_model_info_t::default();
    assert_eq!(unsafe { skysvd_model_info(m.0, &mut info) }, SKYSVD_OK);
    assert_eq!(info.terms, runtime.terms());
    assert_eq!(info.azimuth_count, runtime.axes.azimuth_count);
    assert_eq!(info.elevation_count, runtime.axes.elevation_count);
    assert_eq!(
        info.sun_elevation_min_rad,
        runtime.axes.sun_elevation_min_rad
    );
    assert_eq!(info.top_radius_m, runtime.top_radius_m);
    assert_eq!(info.toa_irradiance_rgb, runtime.toa_irradiance_rgb);
    let aerial = runtime.aerial.as_ref().unwrap();
    assert_eq!(
        (
            info.aerial_terms,
            info.aerial_azimuth_count,
            info.aerial_elevation_count,
            info.aerial_distance_count
        ),
        (
            aerial.terms,
            aerial.axes.azimuth_count,
            aerial.axes.elevation_count,
            aerial.axes.distance_count
        )
    );
    assert_eq!(unsafe { skysvd_has_aerial(m.0) }, 1);

    let (h, sun) = (3000.0, 0.3);
    let map = runtime.sky_map(h, sun);
    let mut out = vec![0f32; map.values.len()];
    assert_eq!(
        unsafe { skysvd_sky_map(m.0, h, sun, out.as_mut_ptr(), out.len()) },
        SKYSVD_OK
    );
    assert_eq!(out, map.values);

    // Texel directions are the axes' sample positions at the (clamped) altitude.
    let (mut az, mut el) = (0.0, 0.0);
    for (row, column) in [(0, 0), (3, 5), (7, 7)] {
        assert_eq!(
            unsafe { skysvd_texel_direction(m.0, 1e9, row, column, &mut az, &mut el) },
            SKYSVD_OK
        );
        assert_eq!(az, runtime.axes.azimuth_rad(column));
        assert_eq!(
            el,
            runtime.axes.elevation_rad(row, runtime.axes.altitude_max_m)
        );
    }

    let directions = [(0.0, 1.0), (2.5, -0.1), (-1.0, 0.02)];
    let (az, el): (Vec<f64>, Vec<f64>) = directions.iter().copied().unzip();
    let mut many = [0f32; 9];
    assert_eq!(
        unsafe {
            skysvd_radiance_many(
                m.0,
                h,
                sun,
                az.as_ptr(),
                el.as_ptr(),
                3,
                many.as_mut_ptr(),
                9,
            )
        },
        SKYSVD_OK
    );
    for (i, (a, e)) in directions.iter().enumerate() {
        let mut one = [0f32; 3];
        assert_eq!(
            unsafe { skysvd_radiance(m.0, h, sun, *a, *e, one.as_mut_ptr()) },
            SKYSVD_OK
        );
        assert_eq!(one, map.radiance(*a, *e));
        assert_eq!(many[3 * i..3 * i + 3], one);
    }

    let normal = [0.3, -0.2, 0.9];
    let mut e = [0f32; 3];
    assert_eq!(
        unsafe { skysvd_irradiance(m.0, h, sun, 1.1, normal.as_ptr(), e.as_mut_ptr()) },
        SKYSVD_OK
    );
    assert_eq!(e, map.irradiance(normal, 1.1));
    let mut sh = [0f32; 27];
    assert_eq!(
        unsafe { skysvd_sh9(m.0, h, sun, 1.1, sh.as_mut_ptr()) },
        SKYSVD_OK
    );
    assert_eq!(sh, *map.sh9(1.1).as_flattened());
    let mut from_sh = [0f32; 3];
    assert_eq!(
        unsafe { skysvd_sh9_irradiance(sh.as_ptr(), normal.as_ptr(), from_sh.as_mut_ptr()) },
        SKYSVD_OK
    );
    assert_eq!(
        from_sh,
        skysvd_runtime::lighting::sh9_irradiance(&map.sh9(1.1), normal)
    );

    let mut l98 = 0.0;
    assert_eq!(unsafe { skysvd_l98(m.0, h, sun, &mut l98) }, SKYSVD_OK);
    assert_eq!(l98, 1.0 / render::Exposure::Auto.scale(&map));
    assert_eq!(
        skysvd_exposure_from_ev100(12.0),
        skysvd_runtime::display::exposure_from_ev100(12.0)
    );
    for x in [0.0, 0.01, 0.5, 1.0, 3.0] {
        assert_eq!(
            skysvd_display_code(x),
            skysvd_runtime::display::display_code(x)
        );
    }
}

/// A volume handle freed on drop.
struct Volume(*mut skysvd_aerial_volume);
unsafe impl Send for Volume {}
unsafe impl Sync for Volume {}
impl Drop for Volume {
    fn drop(&mut self) {
        unsafe { skysvd_aerial_volume_free(self.0) }
    }
}

fn volume(m: &Handle, h: f64, sun: f64) -> Volume {
    let v = unsafe { skysvd_aerial_volume_create(m.0, h, sun) };
    assert!(!v.is_null(), "{}", last_error());
    Volume(v)
}

/// Segments at the eye, short and long, past the ray's end, below the horizon and straight
/// down, in every quadrant of azimuth.
const SEGMENTS: [(f64, f64, f64); 8] = [
    (0.0, 0.3, 0.0),
    (0.4, 0.05, 2500.0),
    (2.9, -0.02, 40e3),
    (-1.2, 0.6, 400e3),
    (1.6, -std::f64::consts::FRAC_PI_2, 1e9),
    (5.0, 0.2, f64::INFINITY),
    (3.1, -0.3, 12e3),
    (-4.0, 1.2, 900.0),
];

#[test]
fn aerial_calls_match_the_runtime() {
    let bytes = synthetic_model_bytes(0.0, 2, true);
    let runtime = SkyModel::from_bytes("synthetic", bytes.clone()).unwrap();
    let m = load(&bytes);
    let (h, sun) = (2500.0, 0.15);
    let map = runtime.sky_map(h, sun);
    let want_volume = runtime.aerial_volume(h, sun).unwrap();
    let v = volume(&m, h, sun);
    let (az, el, d): (Vec<f64>, Vec<f64>, Vec<f64>) = (
        SEGMENTS.iter().map(|s| s.0).collect(),
        SEGMENTS.iter().map(|s| s.1).collect(),
        SEGMENTS.iter().map(|s| s.2).collect(),
    );
    let n = SEGMENTS.len();
    let (mut many_l, mut many_t) = (vec![0f32; 3 * n], vec![0f32; 3 * n]);
    let rc = unsafe {
        skysvd_aerial_volume_lookup_many(
            v.0,
            az.as_ptr(),
            el.as_ptr(),
            d.as_ptr(),
            n,
            many_l.as_mut_ptr(),
            many_l.len(),
            many_t.as_mut_ptr(),
            many_t.len(),
        )
    };
    assert_eq!(rc, SKYSVD_OK, "{}", last_error());
    for (i, &(a, e, dist)) in SEGMENTS.iter().enumerate() {
        let want = want_volume.aerial_perspective(&map, a, e, dist);
        let (mut l, mut t) = ([0f32; 3], [0f32; 3]);
        assert_eq!(
            unsafe { skysvd_aerial_volume_lookup(v.0, a, e, dist, l.as_mut_ptr(), t.as_mut_ptr()) },
            SKYSVD_OK
        );
        assert_eq!((l, t), (want.inscatter, want.transmittance), "segment {i}");
        assert_eq!(
            (&many_l[3 * i..3 * i + 3], &many_t[3 * i..3 * i + 3]),
            (&l[..], &t[..])
        );
        let (mut one_l, mut one_t) = ([0f32; 3], [0f32; 3]);
        let rc = unsafe {
            skysvd_aerial_perspective(
                m.0,
                h,
                sun,
                a,
                e,
                dist,
                one_l.as_mut_ptr(),
                one_t.as_mut_ptr(),
            )
        };
        assert_eq!(rc, SKYSVD_OK);
        assert_eq!((one_l, one_t), (l, t), "one-off segment {i}");
    }
    // The eye, and the whole ray: zero and the sky.
    let (mut l, mut t) = ([0f32; 3], [0f32; 3]);
    unsafe { skysvd_aerial_volume_lookup(v.0, 0.7, 0.2, 0.0, l.as_mut_ptr(), t.as_mut_ptr()) };
    assert_eq!((l, t), ([0.0; 3], [1.0; 3]));
    unsafe {
        skysvd_aerial_volume_lookup(v.0, 0.7, 0.2, f64::INFINITY, l.as_mut_ptr(), t.as_mut_ptr())
    };
    assert_eq!(l, map.radiance(0.7, 0.2));

    // An update is the volume of the new frame, as a fresh one is.
    let (h2, sun2) = (9000.0, -0.05);
    assert_eq!(
        unsafe { skysvd_aerial_volume_update(v.0, m.0, h2, sun2) },
        SKYSVD_OK
    );
    let fresh = volume(&m, h2, sun2);
    let map2 = runtime.sky_map(h2, sun2);
    let want_volume = runtime.aerial_volume(h2, sun2).unwrap();
    for &(a, e, dist) in &SEGMENTS {
        let (mut l1, mut t1, mut l2, mut t2) = ([0f32; 3], [0f32; 3], [0f32; 3], [0f32; 3]);
        unsafe {
            skysvd_aerial_volume_lookup(v.0, a, e, dist, l1.as_mut_ptr(), t1.as_mut_ptr());
            skysvd_aerial_volume_lookup(fresh.0, a, e, dist, l2.as_mut_ptr(), t2.as_mut_ptr());
        }
        let want = want_volume.aerial_perspective(&map2, a, e, dist);
        assert_eq!((l1, t1), (want.inscatter, want.transmittance));
        assert_eq!((l1, t1), (l2, t2));
    }

    // Surface light: the runtime's at the point's altitude and sun, any normal.
    for (hp, sun_p, sun_az, normal) in [
        (0.0, 0.3, 1.1, [0.0, 0.0, 1.0]),
        (1234.5, -0.1, -2.0, [0.3, -0.2, 0.9]),
        (3e4, 1.2, 0.0, [0.0, 5.0, -1.0]),
    ] {
        let light = runtime.surface_light(hp, sun_p).unwrap();
        let (mut st, mut se, mut sk) = ([0f32; 3], [0f32; 3], [0f32; 3]);
        let rc = unsafe {
            skysvd_surface_light(
                m.0,
                hp,
                sun_p,
                sun_az,
                normal.as_ptr(),
                st.as_mut_ptr(),
                se.as_mut_ptr(),
                sk.as_mut_ptr(),
            )
        };
        assert_eq!(rc, SKYSVD_OK, "{}", last_error());
        assert_eq!(st, light.sun_transmittance);
        assert_eq!(se, light.sun_irradiance);
        assert_eq!(sk, light.sky_irradiance(normal, sun_az));
        assert_eq!(st, runtime.sun_transmittance(hp, sun_p));
    }
}

#[test]
fn aerial_calls_reject_bad_input_with_messages() {
    let m = load(&synthetic_model_bytes(0.0, 2, true));
    let plain = load(&synthetic_model_bytes(0.0, 2, false));
    let (mut l, mut t) = ([-7f32; 3], [-7f32; 3]);
    let up = [0.0, 0.0, 1.0];
    // No aerial perspective: its own code, and a message that says what to do.
    assert_eq!(unsafe { skysvd_has_aerial(plain.0) }, 0);
    let mut info = skysvd_model_info_t::default();
    unsafe { skysvd_model_info(plain.0, &mut info) };
    assert_eq!(
        (info.aerial_terms, info.aerial_distance_count),
        (0, 0),
        "{info:?}"
    );
    let rc = unsafe {
        skysvd_aerial_perspective(
            plain.0,
            0.0,
            0.1,
            0.0,
            0.0,
            1e3,
            l.as_mut_ptr(),
            t.as_mut_ptr(),
        )
    };
    assert_eq!(rc, SKYSVD_ERROR_NO_AERIAL);
    assert_eq!(
        last_error(),
        "skysvd_aerial_perspective: the model has no aerial perspective (bake without --no-aerial and compress again)"
    );
    assert!(unsafe { skysvd_aerial_volume_create(plain.0, 0.0, 0.1) }.is_null());
    assert_eq!(skysvd_last_error_code(), SKYSVD_ERROR_NO_AERIAL);
    let rc = unsafe {
        skysvd_surface_light(
            plain.0,
            0.0,
            0.1,
            0.0,
            up.as_ptr(),
            l.as_mut_ptr(),
            l.as_mut_ptr(),
            l.as_mut_ptr(),
        )
    };
    assert_eq!(rc, SKYSVD_ERROR_NO_AERIAL);
    assert!(last_error().starts_with("skysvd_surface_light: "));
    assert_eq!((l, t), ([-7.0; 3], [-7.0; 3]), "outputs untouched");
    let v = volume(&m, 100.0, 0.2);
    assert_eq!(
        unsafe { skysvd_aerial_volume_update(v.0, plain.0, 0.0, 0.1) },
        SKYSVD_ERROR_NO_AERIAL
    );
    // NULLs.
    assert_eq!(unsafe { skysvd_has_aerial(std::ptr::null()) }, 0);
    assert_eq!(skysvd_last_error_code(), SKYSVD_ERROR_NULL);
    assert_eq!(last_error(), "skysvd_has_aerial: model is NULL");
    let null_f = std::ptr::null_mut::<f32>();
    let rc =
        unsafe { skysvd_aerial_perspective(m.0, 0.0, 0.1, 0.0, 0.0, 1e3, l.as_mut_ptr(), null_f) };
    assert_eq!(rc, SKYSVD_ERROR_NULL);
    assert_eq!(
        last_error(),
        "skysvd_aerial_perspective: out_transmittance is NULL"
    );
    assert!(unsafe { skysvd_aerial_volume_create(std::ptr::null(), 0.0, 0.1) }.is_null());
    assert_eq!(last_error(), "skysvd_aerial_volume_create: model is NULL");
    let rc = unsafe { skysvd_aerial_volume_update(std::ptr::null_mut(), m.0, 0.0, 0.1) };
    assert_eq!(rc, SKYSVD_ERROR_NULL);
    assert_eq!(last_error(), "skysvd_aerial_volume_update: volume is NULL");
    let rc = unsafe {
        skysvd_aerial_volume_lookup(
            std::ptr::null(),
            0.0,
            0.0,
            1.0,
            l.as_mut_ptr(),
            t.as_mut_ptr(),
        )
    };
    assert_eq!(rc, SKYSVD_ERROR_NULL);
    assert_eq!(last_error(), "skysvd_aerial_volume_lookup: volume is NULL");
    let rc = unsafe { skysvd_aerial_volume_lookup(v.0, 0.0, 0.0, 1.0, null_f, t.as_mut_ptr()) };
    assert_eq!(rc, SKYSVD_ERROR_NULL);
    assert_eq!(
        last_error(),
        "skysvd_aerial_volume_lookup: out_inscatter is NULL"
    );
    let rc = unsafe {
        skysvd_surface_light(
            m.0,
            0.0,
            0.1,
            0.0,
            std::ptr::null(),
            l.as_mut_ptr(),
            l.as_mut_ptr(),
            l.as_mut_ptr(),
        )
    };
    assert_eq!(rc, SKYSVD_ERROR_NULL);
    assert_eq!(last_error(), "skysvd_surface_light: normal is NULL");
    let rc = unsafe {
        skysvd_surface_light(
            m.0,
            0.0,
            0.1,
            0.0,
            up.as_ptr(),
            l.as_mut_ptr(),
            null_f,
            l.as_mut_ptr(),
        )
    };
    assert_eq!(rc, SKYSVD_ERROR_NULL);
    assert_eq!(
        last_error(),
        "skysvd_surface_light: out_sun_irradiance is NULL"
    );
    unsafe { skysvd_aerial_volume_free(std::ptr::null_mut()) };
    // Short buffers, NULL inputs and overflowing counts of the batch.
    let (az, el, d) = ([0.0, 1.0], [0.1, -0.1], [100.0, 1e4]);
    let (mut bl, mut bt) = ([-7f32; 6], [-7f32; 6]);
    let many = |az: *const f64,
                n: usize,
                l_len: usize,
                t_len: usize,
                bl: &mut [f32; 6],
                bt: &mut [f32; 6]| unsafe {
        skysvd_aerial_volume_lookup_many(
            v.0,
            az,
            el.as_ptr(),
            d.as_ptr(),
            n,
            bl.as_mut_ptr(),
            l_len,
            bt.as_mut_ptr(),
            t_len,
        )
    };
    assert_eq!(
        many(az.as_ptr(), 2, 6, 5, &mut bl, &mut bt),
        SKYSVD_ERROR_BUFFER_TOO_SMALL
    );
    assert_eq!(
        last_error(),
        "skysvd_aerial_volume_lookup_many: out_transmittance holds 5 values, 6 are needed"
    );
    assert_eq!(
        many(az.as_ptr(), 2, 5, 6, &mut bl, &mut bt),
        SKYSVD_ERROR_BUFFER_TOO_SMALL
    );
    assert!(
        last_error().contains("out_inscatter holds 5 values"),
        "{}",
        last_error()
    );
    assert_eq!((bl, bt), ([-7.0; 6], [-7.0; 6]), "outputs untouched");
    assert_eq!(
        many(std::ptr::null(), 2, 6, 6, &mut bl, &mut bt),
        SKYSVD_ERROR_NULL
    );
    assert_eq!(
        last_error(),
        "skysvd_aerial_volume_lookup_many: view_azimuth_rad is NULL"
    );
    assert_eq!(
        many(az.as_ptr(), usize::MAX / 2, 6, 6, &mut bl, &mut bt),
        SKYSVD_ERROR_INVALID
    );
    assert!(last_error().contains("overflow"), "{}", last_error());
    let rc = unsafe {
        skysvd_aerial_volume_lookup_many(
            v.0,
            std::ptr::null(),
            std::ptr::null(),
            std::ptr::null(),
            0,
            null_f,
            0,
            null_f,
            0,
        )
    };
    assert_eq!(rc, SKYSVD_OK);
    assert_eq!(many(az.as_ptr(), 2, 6, 6, &mut bl, &mut bt), SKYSVD_OK);
    assert!(bl.iter().chain(&bt).all(|v| v.is_finite() && *v >= 0.0));
}

#[test]
fn render_display_is_the_runtime_frame() {
    let bytes = synthetic_model_bytes(0.0, 2, true);
    let runtime = SkyModel::from_bytes("synthetic", bytes.clone()).unwrap();
    let m = load(&bytes);
    let (h, sun, sun_az) = (1500.0, 0.004, 2.0);
    let projections = [
        (
            SKYSVD_PROJECTION_PERSPECTIVE,
            render::Projection::Perspective,
            1.2,
        ),
        (SKYSVD_PROJECTION_FISHEYE, render::Projection::Fisheye, 3.0),
        (
            SKYSVD_PROJECTION_EQUIRECT,
            render::Projection::Equirect,
            1.0,
        ),
    ];
    for (code, projection, fov) in projections {
        let camera = skysvd_camera_t {
            yaw_rad: 2.1,
            pitch_rad: 0.05,
            fov_rad: fov,
            projection: code,
            width: 67,
            height: 41,
        };
        let scene = skysvd_scene_t {
            altitude_m: h,
            sun_elevation_rad: sun,
            sun_azimuth_rad: sun_az,
            draw_sun: 1,
        };
        let mut out = vec![0u8; 67 * 41 * 3];
        assert_eq!(
            unsafe {
                skysvd_render_display(m.0, &camera, &scene, 0.7, out.as_mut_ptr(), out.len())
            },
            SKYSVD_OK,
            "{}",
            last_error()
        );
        let map = runtime.sky_map(h, sun);
        let mut frame = vec![];
        render::render_display_into(
            &map,
            &render::Scene {
                sun_elevation_rad: sun,
                sun_azimuth_rad: sun_az,
                sun_radiance: runtime.sun_radiance(h, sun),
                sun_disc: runtime.sun,
            },
            &render::Camera {
                yaw_rad: 2.1,
                pitch_rad: 0.05,
                fov_rad: fov,
                projection,
                width: 67,
                height: 41,
            },
            0.7,
            &DisplayCurve::new(),
            Kernel::Auto,
            &mut frame,
        )
        .unwrap();
        assert_eq!(out, frame.as_flattened(), "{projection:?}");
    }
}

#[test]
fn rust_calls_reject_bad_input_with_messages() {
    let bytes = synthetic_model_bytes(0.0, 2, true);
    let m = load(&bytes);
    let null = std::ptr::null_mut::<f32>();
    assert_eq!(
        unsafe { skysvd_radiance(m.0, 0.0, 0.0, 0.0, 0.0, null) },
        SKYSVD_ERROR_NULL
    );
    assert_eq!(last_error(), "skysvd_radiance: out_rgb is NULL");
    // A misaligned float pointer is refused, not dereferenced.
    let mut raw = [0u8; 16];
    let misaligned = unsafe { raw.as_mut_ptr().add(1) }.cast::<f32>();
    assert_eq!(
        unsafe { skysvd_sun_radiance(m.0, 0.0, 0.0, misaligned) },
        SKYSVD_ERROR_INVALID
    );
    assert!(last_error().contains("not aligned"), "{}", last_error());
    let mut small = [0f32; 5];
    assert_eq!(
        unsafe { skysvd_sky_map(m.0, 0.0, 0.0, small.as_mut_ptr(), small.len()) },
        SKYSVD_ERROR_BUFFER_TOO_SMALL
    );
    assert_eq!(
        last_error(),
        "skysvd_sky_map: out_rgb holds 5 values, 192 are needed"
    );
    // Truncated bytes: a format error that says so.
    let cut = &bytes[..bytes.len() / 2];
    let h = unsafe { skysvd_model_load_bytes(cut.as_ptr(), cut.len()) };
    assert!(h.is_null());
    assert_eq!(skysvd_last_error_code(), SKYSVD_ERROR_FORMAT);
    assert!(last_error().contains("truncated"), "{}", last_error());
    // A path with a NUL-free name that is not there.
    let path = CString::new("/nonexistent/dir/model.skysvd").unwrap();
    assert!(unsafe { skysvd_model_load(path.as_ptr()) }.is_null());
    assert_eq!(skysvd_last_error_code(), SKYSVD_ERROR_IO);
    assert!(last_error().contains("/nonexistent/dir/model.skysvd"));
}

#[test]
fn non_finite_inputs_give_finite_outputs() {
    let bytes = synthetic_model_bytes(0.0, 2, true);
    let m = load(&bytes);
    let specials = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -1e300, 1e300];
    let v = volume(&m, 0.0, 0.0);
    let mut map = vec![0f32; 8 * 8 * 3];
    for &x in &specials {
        for &y in &specials {
            let mut rgb = [0f32; 3];
            let mut sh = [0f32; 27];
            let mut l98 = 0.0;
            unsafe {
                assert_eq!(skysvd_sky_map(m.0, x, y, map.as_mut_ptr(), map.len()), 0);
                assert!(map.iter().all(|v| v.is_finite()), "sky_map({x}, {y})");
                assert_eq!(skysvd_radiance(m.0, x, y, x, y, rgb.as_mut_ptr()), 0);
                assert!(rgb.iter().all(|v| v.is_finite()), "radiance({x}, {y})");
                assert_eq!(skysvd_sun_radiance(m.0, x, y, rgb.as_mut_ptr()), 0);
                assert!(rgb.iter().all(|v| v.is_finite()), "sun({x}, {y})");
                let normal = [x, y, 1.0];
                assert_eq!(
                    skysvd_irradiance(m.0, x, y, x, normal.as_ptr(), rgb.as_mut_ptr()),
                    0
                );
                assert!(rgb.iter().all(|v| v.is_finite()), "irradiance({x}, {y})");
                assert_eq!(skysvd_sh9(m.0, x, y, y, sh.as_mut_ptr()), 0);
                assert!(sh.iter().all(|v| v.is_finite()), "sh9({x}, {y})");
                assert_eq!(skysvd_l98(m.0, x, y, &mut l98), 0);
                assert!(l98.is_finite() && l98 > 0.0, "l98({x}, {y})");
                let mut t = [0f32; 3];
                let mut e = [0f32; 3];
                assert_eq!(
                    skysvd_surface_light(
                        m.0,
                        x,
                        y,
                        x,
                        normal.as_ptr(),
                        t.as_mut_ptr(),
                        e.as_mut_ptr(),
                        rgb.as_mut_ptr()
                    ),
                    0
                );
                assert!(
                    t.iter().chain(&e).chain(&rgb).all(|v| v.is_finite()),
                    "surface_light({x}, {y})"
                );
                assert_eq!(skysvd_aerial_volume_update(v.0, m.0, x, y), 0);
                for &d in &specials {
                    assert_eq!(
                        skysvd_aerial_perspective(
                            m.0,
                            x,
                            y,
                            x,
                            y,
                            d,
                            rgb.as_mut_ptr(),
                            t.as_mut_ptr()
                        ),
                        0
                    );
                    assert!(
                        rgb.iter().chain(&t).all(|v| v.is_finite()),
                        "aerial_perspective({x}, {y}, d {d})"
                    );
                    assert_eq!(
                        skysvd_aerial_volume_lookup(v.0, y, x, d, rgb.as_mut_ptr(), t.as_mut_ptr()),
                        0
                    );
                    assert!(
                        rgb.iter().chain(&t).all(|v| v.is_finite()),
                        "aerial lookup({x}, {y}, d {d})"
                    );
                }
            }
        }
    }
}

#[test]
fn one_handle_serves_many_threads() {
    let bytes = synthetic_model_bytes(0.0, 2, true);
    let m = load(&bytes);
    let reference: Vec<Vec<f32>> = (0..16)
        .map(|i| {
            let mut out = vec![0f32; 192];
            unsafe {
                skysvd_sky_map(
                    m.0,
                    1000.0 * i as f64,
                    0.1 * i as f64,
                    out.as_mut_ptr(),
                    192,
                )
            };
            out
        })
        .collect();
    let v = volume(&m, 4000.0, 0.2);
    let segments: Vec<([f32; 3], [f32; 3])> = SEGMENTS
        .iter()
        .map(|&(az, el, d)| {
            let (mut l, mut t) = ([0f32; 3], [0f32; 3]);
            unsafe { skysvd_aerial_volume_lookup(v.0, az, el, d, l.as_mut_ptr(), t.as_mut_ptr()) };
            (l, t)
        })
        .collect();
    std::thread::scope(|s| {
        for t in 0..8 {
            let (m, reference, v, segments) = (&m, &reference, &v, &segments);
            s.spawn(move || {
                let mut out = vec![0f32; 192];
                for round in 0..200 {
                    let i = (round + t) % 16;
                    let rc = unsafe {
                        skysvd_sky_map(
                            m.0,
                            1000.0 * i as f64,
                            0.1 * i as f64,
                            out.as_mut_ptr(),
                            192,
                        )
                    };
                    assert_eq!(rc, SKYSVD_OK);
                    assert_eq!(out, reference[i]);
                }
                // Lookups of one volume from many threads at once.
                for (i, &(az, el, d)) in SEGMENTS.iter().enumerate() {
                    let (mut l, mut tr) = ([0f32; 3], [0f32; 3]);
                    let rc = unsafe {
                        skysvd_aerial_volume_lookup(v.0, az, el, d, l.as_mut_ptr(), tr.as_mut_ptr())
                    };
                    assert_eq!(rc, SKYSVD_OK);
                    assert_eq!((l, tr), segments[i]);
                }
                // Error messages are per thread.
                let mut small = [0f32; 1];
                let rc = unsafe { skysvd_sky_map(m.0, 0.0, 0.0, small.as_mut_ptr(), t) };
                assert_eq!(rc, SKYSVD_ERROR_BUFFER_TOO_SMALL);
                std::thread::yield_now();
                assert_eq!(
                    last_error(),
                    format!("skysvd_sky_map: out_rgb holds {t} values, 192 are needed")
                );
            });
        }
    });
}

#[test]
fn header_compiles_as_cplusplus() {
    let Ok(probe) = Command::new("c++").arg("--version").output() else {
        println!("skipped: no c++ compiler to check the header's extern \"C\" guards");
        return;
    };
    assert!(probe.status.success());
    let dir = scratch("cplusplus");
    let source = dir.join("use.cpp");
    std::fs::write(
        &source,
        "#include \"skysvd.h\"\nint main() {\n    skysvd_model *m = skysvd_model_load(\"x\");\n    skysvd_model_free(m);\n    return skysvd_display_code(0.5) > 0 ? 0 : 1;\n}\n",
    )
    .unwrap();
    let lib = library_dir();
    let out = Command::new("c++")
        .args(["-std=c++11", "-Wall", "-Wextra", "-Werror", "-I"])
        .arg(repo_root().join("include"))
        .arg(&source)
        .arg("-o")
        .arg(dir.join("use"))
        .arg("-L")
        .arg(&lib)
        .arg(format!("-Wl,-rpath,{}", lib.display()))
        .arg("-lskysvd")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Linking proves the names are unmangled; running proves they resolve.
    let (ok, _, stderr) = run(&dir.join("use"), &[]);
    assert!(ok, "{stderr}");
}

/// A synthetic family of two ground albedos: the synthetic model's rows, then the same rows
/// of another variant (no aerial perspective).
fn synthetic_family_bytes() -> Vec<u8> {
    let parts = [0.0, 0.5]
        .map(|v| SkyModel::from_bytes("part", synthetic_model_bytes(v, 2, false)).unwrap());
    let mut family = parts[0].clone();
    family.condition_grid = ConditionGrid {
        axes: vec![ConditionAxis {
            condition: 2,
            values: vec![0.0, 1.0],
        }],
    };
    family.conditions = Conditions {
        ground_albedo: Some(0.0),
        ..Default::default()
    };
    family.row_scale.extend(&parts[1].row_scale);
    family.groups[0].s.extend(&parts[1].groups[0].s);
    family.sun_transmittance.extend(&parts[1].sun_transmittance);
    family.to_bytes()
}

#[test]
fn conditions_calls_select_a_family_member() {
    let bytes = synthetic_family_bytes();
    let runtime = SkyModel::from_bytes("family", bytes.clone()).unwrap();
    let m = load(&bytes);
    let (mut c, mut axes) = ([0.0f64; 3], 7usize);
    assert_eq!(
        unsafe { skysvd_model_conditions(m.0, c.as_mut_ptr(), &mut axes) },
        SKYSVD_OK
    );
    assert!(
        c[0].is_nan() && c[1].is_nan() && c[2] == 0.0 && axes == 1,
        "{c:?} {axes}"
    );
    let map = |h: &Handle| {
        let mut out = vec![0.0f32; runtime.axes.directions() * 3];
        assert_eq!(
            unsafe { skysvd_sky_map(h.0, 900.0, 0.3, out.as_mut_ptr(), out.len()) },
            SKYSVD_OK
        );
        out
    };
    let dark = map(&m);
    assert_eq!(
        unsafe { skysvd_model_set_conditions(m.0, f64::NAN, f64::NAN, 0.25) },
        SKYSVD_OK
    );
    let mut expect = runtime.clone();
    expect
        .set_conditions(&Conditions {
            ground_albedo: Some(0.25),
            ..Default::default()
        })
        .unwrap();
    assert_eq!(map(&m), expect.sky_map(900.0, 0.3).values);
    assert_ne!(map(&m), dark);
    // A condition the family does not vary: refused, the selection unchanged.
    assert_eq!(
        unsafe { skysvd_model_set_conditions(m.0, 20.0, f64::NAN, 1.0) },
        SKYSVD_ERROR_INVALID
    );
    assert!(
        last_error().contains("varying only ground_albedo"),
        "{}",
        last_error()
    );
    unsafe { skysvd_model_conditions(m.0, c.as_mut_ptr(), std::ptr::null_mut()) };
    assert_eq!(c[2], 0.25);
    // A model of one atmosphere refuses any other condition; NULL handles are named.
    let single = load(&synthetic_model_bytes(0.0, 2, false));
    assert_eq!(
        unsafe { skysvd_model_set_conditions(single.0, f64::NAN, 300.0, f64::NAN) },
        SKYSVD_ERROR_INVALID
    );
    assert!(
        last_error().contains("holds one atmosphere"),
        "{}",
        last_error()
    );
    assert_eq!(
        unsafe { skysvd_model_set_conditions(std::ptr::null_mut(), 1.0, 1.0, 1.0) },
        SKYSVD_ERROR_NULL
    );
    assert_eq!(
        unsafe { skysvd_model_conditions(m.0, std::ptr::null_mut(), std::ptr::null_mut()) },
        SKYSVD_ERROR_NULL
    );
}
