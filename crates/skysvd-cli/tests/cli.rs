//! The `skysvd` command on bad input: a clear message naming what is wrong, a non-zero exit,
//! nothing on stdout, no panic; and a tiny end-to-end bake → compress → render → query run.

use std::io::Write;
use std::process::{Command, Output, Stdio};

fn skysvd(args: &[&str], stdin: &str) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_skysvd"))
        .args(args)
        .env(
            "SKYSVD_CACHE_DIR",
            std::env::temp_dir().join("skysvd-cli-test-cache"),
        )
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // A command that refuses its arguments may exit before reading stdin: a broken pipe then
    // is its answer, not a failure of the test.
    if let Err(e) = child.stdin.take().unwrap().write_all(stdin.as_bytes()) {
        assert_eq!(e.kind(), std::io::ErrorKind::BrokenPipe, "{e}");
    }
    child.wait_with_output().unwrap()
}

fn fails_with(args: &[&str], stdin: &str, needle: &str) {
    let out = skysvd(args, stdin);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{args:?} should fail");
    assert!(
        out.stdout.is_empty(),
        "{args:?} printed to stdout: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    assert!(
        err.contains(needle),
        "{args:?}: '{err}' should mention '{needle}'"
    );
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
}

const HEADER: &str = "altitude_m,sun_elevation_deg,view_azimuth_deg,view_elevation_deg\n";

#[test]
fn query_rejects_bad_rows_with_line_numbers() {
    fails_with(
        &["query", "-q"],
        &format!("{HEADER}0,30,0,90\n0,NaN,0,1\n"),
        "line 3",
    );
    fails_with(
        &["query", "-q"],
        &format!("{HEADER}0,30,0,91\n"),
        "view elevation",
    );
    fails_with(
        &["query", "-q"],
        &format!("{HEADER}-5,30,0,10\n"),
        "altitude",
    );
    fails_with(
        &["query", "-q"],
        &format!("{HEADER}0,-45,0,10\n"),
        "sun elevation",
    );
    fails_with(
        &["query", "-q"],
        &format!("{HEADER}0,30,0\n"),
        "4 comma-separated",
    );
    fails_with(&["query", "-q"], "x,y\n", "header");
    fails_with(&["query", "-q"], "", "empty");
    fails_with(
        &["query", "-q", "--atmosphere", "venus"],
        HEADER,
        "neither a preset",
    );
    fails_with(&["query", "-q", "--orders", "500"], HEADER, "--orders");
}

#[test]
fn bad_files_and_flags_are_named() {
    let dir = std::env::temp_dir().join(format!("skysvd-cli-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad_toml = dir.join("bad.toml");
    std::fs::write(
        &bad_toml,
        "name = \"x\"\nbottom_radius_m = 1.0\ntop_radius_m = 0.5\nsolar_irradiance = 1.0\n",
    )
    .unwrap();
    fails_with(
        &["query", "-q", "--atmosphere", bad_toml.to_str().unwrap()],
        HEADER,
        "top_radius_m",
    );
    let garbage = dir.join("garbage.skysvd");
    std::fs::write(&garbage, b"SKYSVDMD\x01\x00\x00\x00garbage garbage garbage").unwrap();
    fails_with(
        &[
            "render",
            garbage.to_str().unwrap(),
            "-o",
            dir.join("x.png").to_str().unwrap(),
        ],
        "",
        "garbage.skysvd",
    );
    fails_with(&["view", garbage.to_str().unwrap()], "", "garbage.skysvd");
    fails_with(&["compress", garbage.to_str().unwrap()], "", "magic");
    fails_with(
        &[
            "bake",
            "-q",
            "--sky-map",
            "64x63",
            "-o",
            dir.join("t.skytable").to_str().unwrap(),
        ],
        "",
        "even",
    );
    fails_with(
        &[
            "bake",
            "-q",
            "--sky-map",
            "big",
            "-o",
            dir.join("t.skytable").to_str().unwrap(),
        ],
        "",
        "--sky-map",
    );
    assert!(
        !dir.join("t.skytable").exists(),
        "a failed bake leaves no file"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn tiny_pipeline_end_to_end() {
    let dir = std::env::temp_dir().join(format!("skysvd-cli-e2e-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let table = dir.join("t.skytable");
    let model = dir.join("m.skysvd");
    let image = dir.join("sky.png");
    let p = |p: &std::path::Path| p.to_str().unwrap().to_string();
    let ok = |args: &[&str]| {
        let out = skysvd(args, "");
        assert!(
            out.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        out
    };
    ok(&[
        "bake",
        "-q",
        "--atmosphere",
        "rayleigh",
        "--altitudes",
        "3",
        "--sun-elevations",
        "6",
        "--sky-map",
        "16x16",
        "--ground-albedo",
        "0.4",
        "-o",
        &p(&table),
    ]);
    ok(&[
        "compress",
        "-q",
        &p(&table),
        "-o",
        &p(&model),
        "--terms",
        "6",
    ]);
    let eval = ok(&[
        "eval",
        "-q",
        &p(&table),
        &p(&model),
        "--json",
        "--offgrid-skies",
        "2",
        "--offgrid-directions",
        "8",
    ]);
    let json = String::from_utf8_lossy(&eval.stdout);
    for key in [
        "terms",
        "model_bytes",
        "fixed_max_code_error",
        "adaptive_max_code_error",
        "adaptive_p999_code_error",
        "relative_rms_error",
        "offgrid_adaptive_max_code_error",
        "offgrid_relative_rms_error",
    ] {
        assert!(
            json.contains(&format!("\"{key}\"")),
            "eval --json lacks {key}: {json}"
        );
    }
    ok(&[
        "render",
        &p(&model),
        "-q",
        "-o",
        &p(&image),
        "--width",
        "64",
        "--height",
        "32",
    ]);
    let png = std::fs::read(&image).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    // The compressed model answers query rows; positive radiance up, a blue zenith at noon.
    let rows = format!("{HEADER}0,60,0,89\n1000,10,180,-30\n");
    let out = skysvd(&["query", "-q", "--model", &p(&model)], &rows);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 3, "{text}");
    assert!(lines[0].ends_with(",r,g,b,luminance_cd_m2"));
    let zenith: Vec<f64> = lines[1].split(',').map(|v| v.parse().unwrap()).collect();
    assert!(
        zenith[4..].iter().all(|v| v.is_finite() && *v > 0.0),
        "{text}"
    );
    assert!(zenith[6] > zenith[4], "zenith bluer than red: {text}");
    // The model answers the conditions it was baked under, and names them when asked others.
    let albedo = |a: &str| {
        format!("altitude_m,sun_elevation_deg,view_azimuth_deg,view_elevation_deg,ground_albedo\n0,60,0,89,{a}\n")
    };
    let same = skysvd(&["query", "-q", "--model", &p(&model)], &albedo("0.4"));
    assert!(
        same.status.success(),
        "{}",
        String::from_utf8_lossy(&same.stderr)
    );
    let same = String::from_utf8_lossy(&same.stdout).to_string();
    assert_eq!(
        same.lines()
            .nth(1)
            .unwrap()
            .split(',')
            .skip(5)
            .collect::<Vec<_>>(),
        lines[1].split(',').skip(4).collect::<Vec<_>>()
    );
    fails_with(
        &["query", "--model", &p(&model)],
        &albedo("0.1"),
        "ground albedo 0.1 was asked for, but the model holds one atmosphere",
    );
    fails_with(
        &["query", "--model", &p(&model)],
        &albedo("0.1"),
        "(ground albedo 0.4)",
    );
    fails_with(
        &[
            "bake",
            "-q",
            "--atmosphere",
            "rayleigh",
            "--visibility-km",
            "20",
            "-o",
            &p(&dir.join("x.skytable")),
        ],
        "",
        "no aerosol",
    );
    assert!(!dir.join("x.skytable").exists());
    fails_with(
        &["query", "--model", &p(&model), "--wavelengths", "440"],
        &rows,
        "cannot be used with",
    );
    fails_with(
        &["query", "--model", &p(&dir.join("missing.skysvd"))],
        &rows,
        "missing.skysvd",
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn query_answers_segments_with_their_transmittance() {
    // Aerial perspective rows: in-scatter over the first distance_m metres, then the segment's
    // transmittance; an empty distance is the whole ray, and it matches the plain query.
    let header = "altitude_m,sun_elevation_deg,view_azimuth_deg,view_elevation_deg,distance_m\n";
    let rows = "0,30,0,10,0\n0,30,0,10,1000\n0,30,0,10,100000\n0,30,0,10,\n";
    let out = skysvd(
        &["query", "-q", "--atmosphere", "rayleigh"],
        &format!("{header}{rows}"),
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "altitude_m,sun_elevation_deg,view_azimuth_deg,view_elevation_deg,distance_m,r,g,b,luminance_cd_m2,transmittance_r,transmittance_g,transmittance_b"
    );
    let values: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').skip(5).map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(values[0], vec![0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0]);
    for c in 0..3 {
        // In-scatter grows and transmittance falls with distance; blue is scattered most.
        assert!(values[1][c] < values[2][c] && values[2][c] <= values[3][c]);
        assert!(values[1][4 + c] > values[2][4 + c] && values[2][4 + c] >= values[3][4 + c]);
    }
    assert!(
        values[2][6] < values[2][4],
        "blue must be dimmed more than red"
    );
    let whole = skysvd(
        &["query", "-q", "--atmosphere", "rayleigh"],
        &format!("{HEADER}0,30,0,10\n"),
    );
    let whole: Vec<f64> = String::from_utf8(whole.stdout)
        .unwrap()
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .skip(4)
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(whole, values[3][..4].to_vec());
    // Bad distances and a model (which holds no aerial perspective yet) are refused.
    fails_with(
        &["query", "-q", "--atmosphere", "rayleigh"],
        &format!("{header}0,30,0,10,-1\n"),
        "distance_m",
    );
    fails_with(
        &["query", "-q", "--atmosphere", "rayleigh"],
        &format!("{header}0,30,0,10\n"),
        "expected 5",
    );
}

/// Parses a query's output rows into the values after the input columns.
fn answers(out: &Output, inputs: usize) -> Vec<Vec<f64>> {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .skip(inputs)
                .map(|v| v.parse().unwrap())
                .collect()
        })
        .collect()
}

#[test]
fn query_answers_each_row_under_its_own_conditions() {
    // Interleaved conditions come back in input order, each as if asked alone; empty fields
    // are the atmosphere's own; the columns may come in any order.
    let header =
        "altitude_m,sun_elevation_deg,view_azimuth_deg,view_elevation_deg,ozone_du,visibility_km\n";
    let rows = [
        "0,10,0,2,,20",
        "0,-3,0,90,450,",
        "0,10,0,2,,",
        "0,10,0,2,,20",
    ];
    let earth = ["query", "-q", "--orders", "1"];
    let mixed = answers(
        &skysvd(&earth, &format!("{header}{}\n", rows.join("\n"))),
        6,
    );
    for (row, got) in rows.iter().zip(&mixed) {
        let alone = answers(&skysvd(&earth, &format!("{header}{row}\n")), 6);
        assert_eq!(&alone[0], got, "{row}");
    }
    assert_ne!(mixed[0], mixed[2], "visibility 20 km must change the sky");
    assert_eq!(mixed[0], mixed[3]);
    let plain = answers(&skysvd(&earth, &format!("{HEADER}0,10,0,2\n")), 4);
    assert_eq!(plain[0], mixed[2]);
    // A brighter ground brightens the sky (orders >= 2 carry the ground's light).
    let albedo = "altitude_m,sun_elevation_deg,view_azimuth_deg,view_elevation_deg,ground_albedo\n0,30,90,10,0\n0,30,90,10,1\n";
    let lit = answers(
        &skysvd(
            &["query", "-q", "--orders", "2", "--atmosphere", "rayleigh"],
            albedo,
        ),
        5,
    );
    assert!((0..3).all(|c| lit[1][c] > lit[0][c]), "{lit:?}");
    let h = |cols: &str, row: &str| {
        format!("altitude_m,sun_elevation_deg,view_azimuth_deg,view_elevation_deg,{cols}\n{row}\n")
    };
    for (input, why) in [
        (h("visibility_km", "0,10,0,2,400"), "line 2: earth: visibility_km: 400 km is beyond what 'earth' allows: its air without aerosols already limits the visibility to 288.5 km"),
        (h("visibility_km", "0,10,0,2,NaN"), "line 2: column visibility_km ('NaN') is not a finite number"),
        (h("ozone_du", "0,10,0,2,-5"), "line 2: invalid ozone_du: -5 DU is outside 0..=1000 DU"),
        (h("ground_albedo", "0,10,0,2,2"), "ground_albedo: 2 is outside 0..=1"),
        (h("ground_albedo,ground_albedo", "0,10,0,2,1,1"), "column 'ground_albedo' appears twice"),
        (h("haze", "0,10,0,2,1"), "unknown column 'haze'"),
        (h("ground_albedo", "0,10,0,2"), "expected 5 comma-separated values"),
    ] {
        fails_with(&earth, &input, why);
    }
    fails_with(
        &["query", "-q", "--atmosphere", "rayleigh"],
        &h("ozone_du", "0,10,0,2,300"),
        "needs one constituent named 'ozone'",
    );
    // Each distinct condition is a solve: a file asking for too many is refused before any.
    let path = std::env::temp_dir().join(format!("skysvd-conditions-{}.csv", std::process::id()));
    let many: Vec<String> = (0..65)
        .map(|i| format!("0,10,0,2,{}", i as f64 / 100.0))
        .collect();
    std::fs::write(&path, h("ground_albedo", &many.join("\n"))).unwrap();
    fails_with(
        &["query", "-q", path.to_str().unwrap()],
        "",
        "line 66: more than 64 distinct conditions",
    );
    std::fs::remove_file(&path).ok();
}

#[test]
fn a_family_compresses_from_shards_and_answers_between_them() {
    let dir = std::env::temp_dir().join(format!("skysvd-cli-family-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = |name: &str| dir.join(name).to_str().unwrap().to_string();
    let bake = |albedo: &str, out: &str| {
        let args = [
            "bake",
            "-q",
            "--atmosphere",
            "rayleigh",
            "--orders",
            "2",
            "--altitudes",
            "3",
            "--sun-elevations",
            "5",
            "--sky-map",
            "16x16",
            "--no-aerial",
            "--ground-albedo",
            albedo,
            "-o",
            out,
        ];
        let out = skysvd(&args, "");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    };
    bake("0.2", &p("a.skytable"));
    bake("0.8", &p("b.skytable"));
    let out = skysvd(
        &[
            "compress",
            "-q",
            &p("b.skytable"),
            &p("a.skytable"),
            "-o",
            &p("f.skysvd"),
            "--offgrid-skies",
            "2",
            "--offgrid-directions",
            "8",
        ],
        "",
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("a family of 2 tables (ground_albedo 0.2/0.8)"),
        "{err}"
    );
    assert!(
        err.contains("at the default conditions (ground albedo 0.8)"),
        "{err}"
    );
    assert!(
        err.contains("between the baked conditions (ground albedo 0.5)"),
        "{err}"
    );
    assert!(
        err.contains("warning: the family varies ground_albedo"),
        "{err}"
    );
    // Rows at, between and beyond the baked albedos; radiance grows with the albedo.
    let rows = "altitude_m,sun_elevation_deg,view_azimuth_deg,view_elevation_deg,ground_albedo\n0,30,90,10,0.2\n0,30,90,10,0.5\n0,30,90,10,0.8\n0,30,90,10,1\n0,30,90,10,\n";
    let got = answers(
        &skysvd(&["query", "-q", "--model", &p("f.skysvd")], rows),
        5,
    );
    for c in 0..3 {
        assert!(got[0][c] < got[1][c] && got[1][c] < got[2][c], "{got:?}");
    }
    assert_eq!(got[3], got[2], "clamped to the last albedo");
    assert_eq!(got[4], got[2], "empty: the default (the first table's)");
    fails_with(
        &["query", "--model", &p("f.skysvd")],
        "altitude_m,sun_elevation_deg,view_azimuth_deg,view_elevation_deg,ozone_du\n0,30,90,10,250\n",
        "a family varying only ground_albedo",
    );
    fails_with(
        &["eval", "-q", &p("a.skytable"), &p("f.skysvd")],
        "",
        "is a model family",
    );
    // Shards that do not make a grid, or are not one atmosphere, are refused by name.
    fails_with(
        &[
            "compress",
            "-q",
            &p("a.skytable"),
            &p("a.skytable"),
            "-o",
            &p("g.skysvd"),
        ],
        "",
        "nothing to interpolate",
    );
    assert!(!dir.join("g.skysvd").exists());
    std::fs::remove_dir_all(&dir).ok();
}
