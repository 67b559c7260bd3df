//! The GLSL of shaders/ validates with naga, the committed translations in shaders/generated/
//! are exactly what it gives, the harness reaches every library function, and broken GLSL is
//! reported at its file and line.

use std::path::{Path, PathBuf};
use std::process::Command;

use skysvd_shaders::{
    compile_entry, entries, generate, stale, uncovered_library_functions, Entry, Error, Phase,
    Sources, GENERATED_DIR, HARNESS, LIBRARY,
};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

#[test]
fn committed_translations_match_the_glsl() {
    let generation = generate(&Sources::new(root()), &[]).unwrap_or_else(|f| panic!("{f}"));
    let problems = stale(&generation.files, &root().join(GENERATED_DIR));
    assert!(
        problems.is_empty(),
        "{GENERATED_DIR} is stale — run `cargo run -p skysvd-shaders`:\n  {}",
        problems.join("\n  ")
    );
    // Every entry of shaders/ was compiled, and the package's four plus the harness written.
    let list = entries(&root()).unwrap();
    assert_eq!(generation.compiled.len(), list.len());
    let written: Vec<&str> = list.iter().filter_map(|e| e.output.as_deref()).collect();
    for name in [
        "fullscreen.vert",
        "reconstruct.frag",
        "sky.frag",
        "probe.frag",
        "skysvd_common_harness.frag",
    ] {
        assert!(
            written.contains(&name),
            "{name} is not written out: {written:?}"
        );
    }
    assert_eq!(generation.files.len(), 4 * written.len());
}

/// Function definitions of the library by a plain text scan: `TYPE NAME(... {` at column 0.
fn library_functions_by_text(text: &str) -> Vec<String> {
    text.lines()
        .filter(|l| l.trim_end().ends_with('{') && !l.starts_with([' ', '\t', '/', '#', '}']))
        .filter_map(|l| {
            let mut words = l.split(|c: char| c.is_whitespace() || c == '(');
            let (ty, name) = (words.next()?, words.next()?);
            (ty != "struct" && !name.is_empty()).then(|| name.to_string())
        })
        .collect()
}

#[test]
fn harness_reaches_every_library_function() {
    let sources = Sources::new(root());
    let harness = Entry {
        file: HARNESS.into(),
        stage: skysvd_shaders::ShaderStage::Fragment,
        output: None,
    };
    let c = compile_entry(&sources, &harness, &[]).unwrap_or_else(|e| panic!("{e}"));
    let mut by_naga: Vec<String> = c
        .defined_functions
        .iter()
        .filter(|(_, file)| file == LIBRARY)
        .map(|(n, _)| n.clone())
        .collect();
    let mut by_text = library_functions_by_text(&sources.read(LIBRARY).unwrap());
    by_naga.sort();
    by_text.sort();
    assert!(!by_text.is_empty());
    assert_eq!(
        by_naga, by_text,
        "naga's functions of {LIBRARY} vs a text scan"
    );
    assert_eq!(uncovered_library_functions(&c), Vec::<String>::new());
}

#[test]
fn a_library_function_the_harness_skips_is_reported() {
    let text = Sources::new(root()).read(LIBRARY).unwrap()
        + "\nfloat skysvd_not_in_the_harness(float x) {\n  return 2.0 * x;\n}\n";
    let sources = Sources::new(root()).with_override(LIBRARY, text);
    let failures = generate(&sources, &[]).unwrap_err();
    let coverage: Vec<&Error> = failures
        .0
        .iter()
        .filter(|e| e.phase == Phase::Coverage)
        .collect();
    assert_eq!(coverage.len(), 1, "{failures}");
    assert!(
        coverage[0]
            .to_string()
            .contains("skysvd_not_in_the_harness"),
        "{failures}"
    );
}

/// The library with `code` inserted as the first line of the first function's body, and that
/// line's number.
fn library_with(code: &str) -> (String, u32) {
    let text = Sources::new(root()).read(LIBRARY).unwrap();
    let mut out = String::new();
    let mut at = None;
    for (i, line) in text.lines().enumerate() {
        out.push_str(line);
        out.push('\n');
        if at.is_none() && !library_functions_by_text(line).is_empty() {
            out.push_str(code);
            out.push('\n');
            at = Some(i as u32 + 2);
        }
    }
    (out, at.expect("a function in the library"))
}

/// The failures of every entry that includes the library, given its broken text.
fn failures_with_library(text: String) -> Vec<Error> {
    let sources = Sources::new(root()).with_override(LIBRARY, text);
    let failures = generate(&sources, &[])
        .expect_err("the broken library was accepted")
        .0;
    let includers = [
        "shaders/sky.frag.glsl",
        "shaders/probe.frag.glsl",
        "shaders/reconstruct.frag.glsl",
        HARNESS,
    ];
    for entry in includers {
        assert!(
            failures.iter().any(|e| e.entry == entry),
            "{entry} did not fail"
        );
    }
    failures
}

#[test]
fn a_type_error_in_the_library_is_reported_at_its_line() {
    let (text, line) = library_with("  vec3 skysvd_broken = vec2(1.0, 2.0);");
    for e in failures_with_library(text) {
        assert!(matches!(e.phase, Phase::Parse | Phase::Validate), "{e}");
        let here = e
            .diagnostics
            .iter()
            .any(|d| d.file.as_deref() == Some(LIBRARY) && d.line == Some(line));
        assert!(here, "not reported at {LIBRARY}:{line}: {e}");
        assert!(
            e.to_string().contains(&format!("{LIBRARY}:{line}: ")),
            "{e}"
        );
    }
}

#[test]
fn the_validator_itself_rejects_what_the_parser_accepts() {
    // A bool in a uniform block parses, but is not host-shareable: naga's Validator says so.
    let text = Sources::new(root()).read(LIBRARY).unwrap() + "uniform bool u_broken;\n";
    let line = text.lines().count() as u32;
    let failures = failures_with_library(text);
    let es = failures
        .iter()
        .find(|e| e.entry == "shaders/sky.frag.glsl")
        .unwrap();
    assert_eq!(es.phase, Phase::Validate, "{es}");
    assert!(
        es.diagnostics
            .iter()
            .any(|d| d.file.as_deref() == Some(LIBRARY) && d.line == Some(line)),
        "not reported at {LIBRARY}:{line}: {es}"
    );
}

#[test]
fn desktop_entries_translate_to_the_same_shaders_as_the_es_ones() {
    let sources = Sources::new(root());
    let list = entries(&root()).unwrap();
    let mut pairs = 0;
    for desktop in list
        .iter()
        .filter(|e| e.file.starts_with("shaders/desktop/"))
    {
        let es_file = desktop.file.replace("shaders/desktop/", "shaders/");
        let Some(es) = list.iter().find(|e| e.file == es_file) else {
            continue;
        };
        let a = compile_entry(&sources, desktop, &[])
            .unwrap()
            .wgsl()
            .unwrap();
        let b = compile_entry(&sources, es, &[]).unwrap().wgsl().unwrap();
        assert_eq!(
            a, b,
            "{} and {es_file} differ once translated",
            desktop.file
        );
        pairs += 1;
    }
    assert!(pairs >= 4, "only {pairs} desktop/ES pairs");
}

#[test]
fn defines_reach_the_translation() {
    let sources = Sources::new(root());
    let entry = Entry {
        file: "shaders/reconstruct.frag.glsl".into(),
        stage: skysvd_shaders::ShaderStage::Fragment,
        output: None,
    };
    let define = [("SKYSVD_TERM_VECTORS".to_string(), "5".to_string())];
    let c = compile_entry(&sources, &entry, &define).unwrap();
    assert!(c
        .translated
        .text()
        .contains("\n#define SKYSVD_TERM_VECTORS 5\n"));
    // The define bounds the loop over term vectors (the s values come from a texture).
    let (hlsl, _) = c.hlsl().unwrap();
    assert!(hlsl.contains("< int(5))"), "{hlsl}");
}

fn tool(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join(name))
        .find(|p| p.is_file())
}

fn run(cmd: &mut Command) -> Result<(), String> {
    let out = cmd.output().map_err(|e| format!("{cmd:?}: {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "{cmd:?}: {}\n{}{}",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        ))
    }
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("skysvd-shaders-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Google's WGSL compiler, where installed, accepts every generated WGSL file (a check
/// independent of naga).
#[test]
fn tint_accepts_the_wgsl() {
    let Some(tint) = tool("tint") else {
        eprintln!("skipped: tint is not on PATH");
        return;
    };
    let generation = generate(&Sources::new(root()), &[]).unwrap_or_else(|f| panic!("{f}"));
    let dir = scratch("tint");
    let mut errors = Vec::new();
    for f in generation
        .files
        .iter()
        .filter(|f| f.name.ends_with(".wgsl"))
    {
        let input = dir.join(&f.name);
        std::fs::write(&input, &f.text).unwrap();
        let output = dir.join(format!("out-{}", f.name));
        if let Err(e) = run(Command::new(&tint)
            .arg("-f")
            .arg("wgsl")
            .arg(&input)
            .arg("-o")
            .arg(&output))
        {
            errors.push(e);
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    assert!(errors.is_empty(), "{}", errors.join("\n"));
}

/// glslang, where installed, compiles every translation (`*.vk.glsl`, Vulkan semantics, to
/// SPIR-V that spirv-val accepts when it is installed) and every original entry, includes
/// resolved, in its own dialect (GLSL ES 3.00 or 3.30).
#[test]
fn glslang_accepts_the_translations_and_the_original_entries() {
    let Some(glslang) = tool("glslangValidator") else {
        eprintln!("skipped: glslangValidator is not on PATH");
        return;
    };
    let spirv_val = tool("spirv-val");
    let sources = Sources::new(root());
    let dir = scratch("glslang");
    let mut errors = Vec::new();
    for entry in entries(&root()).unwrap() {
        let stage = match entry.stage {
            skysvd_shaders::ShaderStage::Vertex => "vert",
            _ => "frag",
        };
        let c = compile_entry(&sources, &entry, &[]).unwrap_or_else(|e| panic!("{e}"));
        let base = entry.file.replace('/', "_");
        let vk = dir.join(format!("{base}.vk.glsl"));
        std::fs::write(&vk, c.translated.text()).unwrap();
        let spv = dir.join(format!("{base}.spv"));
        let compiled = run(Command::new(&glslang)
            .args(["-V", "-S", stage, "-o"])
            .arg(&spv)
            .arg(&vk));
        match (compiled, &spirv_val) {
            (Err(e), _) => errors.push(e),
            (Ok(()), Some(val)) => errors.extend(run(Command::new(val).arg(&spv)).err()),
            (Ok(()), None) => {}
        }
        if entry.file == HARNESS {
            continue; // already Vulkan GLSL
        }
        let original = dir.join(format!("{base}.original.glsl"));
        let text: String = sources
            .assemble(&entry.file)
            .unwrap()
            .iter()
            .map(|l| l.text.clone() + "\n")
            .collect();
        std::fs::write(&original, text).unwrap();
        errors.extend(run(Command::new(&glslang).args(["-S", stage]).arg(&original)).err());
    }
    let _ = std::fs::remove_dir_all(&dir);
    assert!(errors.is_empty(), "{}", errors.join("\n"));
}

/// (name, location) of an entry point's user inputs (`outputs` false) or outputs (true).
fn interface(c: &skysvd_shaders::Compiled, outputs: bool) -> Vec<(String, u32)> {
    let ep = &c.module.entry_points[0];
    let location = |b: &Option<naga::Binding>| match b {
        Some(naga::Binding::Location { location, .. }) => Some(*location),
        _ => None,
    };
    if !outputs {
        return ep
            .function
            .arguments
            .iter()
            .filter_map(|a| Some((a.name.clone()?, location(&a.binding)?)))
            .collect();
    }
    let Some(result) = &ep.function.result else {
        return Vec::new();
    };
    match &c.module.types[result.ty].inner {
        naga::TypeInner::Struct { members, .. } => members
            .iter()
            .filter_map(|m| Some((m.name.clone()?, location(&m.binding)?)))
            .collect(),
        _ => Vec::new(),
    }
}

/// Locations are assigned in declaration order: a vertex stage and the fragment stage of the
/// same name (ground.vert / ground.frag) must agree on every varying.
#[test]
fn varyings_have_the_same_locations_in_both_stages() {
    let sources = Sources::new(root());
    let list = entries(&root()).unwrap();
    let mut pairs = 0;
    for vert in list.iter().filter(|e| e.file.ends_with(".vert.glsl")) {
        let frag_file = vert.file.replace(".vert.glsl", ".frag.glsl");
        let Some(frag) = list.iter().find(|e| e.file == frag_file) else {
            continue;
        };
        let outs = interface(&compile_entry(&sources, vert, &[]).unwrap(), true);
        let ins = interface(&compile_entry(&sources, frag, &[]).unwrap(), false);
        for (name, at) in &ins {
            let there = outs.iter().find(|(n, _)| n == name).map(|(_, l)| *l);
            assert_eq!(
                there,
                Some(*at),
                "{name}: {} location {at}, {} {there:?}",
                frag.file,
                vert.file
            );
        }
        pairs += usize::from(!ins.is_empty());
    }
    assert!(
        pairs >= 1,
        "no vertex/fragment pair with varyings was checked"
    );
}
