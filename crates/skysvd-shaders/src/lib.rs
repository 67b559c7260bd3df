//! skysvd-shaders — checks the GLSL of `shaders/` (the source of truth) with naga and writes
//! its HLSL, MSL and WGSL translations to `shaders/generated/`.
//!
//! naga's GLSL frontend reads only Vulkan-style GLSL 4.40–4.60 (explicit bindings and
//! locations, separate textures and samplers, uniforms in blocks), so every entry shader is
//! first translated mechanically from GLSL ES 3.00 / 3.30 ([`translate`]); the translation is
//! written next to the outputs (`*.vk.glsl`). Then:
//!
//! 1. every entry under `shaders/` (the package's, `desktop/` and `viewer/`) and the library
//!    harness `harness/skysvd_common_harness.frag.glsl` (which calls every function of
//!    `shaders/skysvd_common.glsl`) is parsed and validated ([`compile::CAPABILITIES`]: none
//!    beyond the baseline), errors naming the original file and line;
//! 2. each module, reduced to what its entry point reaches, is written by the WGSL, HLSL
//!    (shader model 5.0), MSL (2.0) and GLSL (ES 3.00, 3.30) backends;
//! 3. the package's entries (`shaders/*.{vert,frag}.glsl`) and the harness get their
//!    `.vk.glsl`, `.wgsl`, `.hlsl` and `.metal` files in `shaders/generated/`
//!    ([`generate`]); the crate's test fails when those differ from the committed ones.
//!
//! `cargo run -p skysvd-shaders` rewrites `shaders/generated/`; `-- --check` only compares.

pub mod compile;
pub mod source;
pub mod translate;

use std::fmt;
use std::path::Path;

pub use compile::{Compiled, Resource, ResourceKind};
use naga::back::glsl;
pub use naga::ShaderStage;
pub use source::{Line, Origin, Sources};

/// The directory (relative to the repository root) of the generated files.
pub const GENERATED_DIR: &str = "shaders/generated";

/// The library harness, relative to the repository root.
pub const HARNESS: &str = "crates/skysvd-shaders/harness/skysvd_common_harness.frag.glsl";

/// The pure-function library the harness exercises.
pub const LIBRARY: &str = "shaders/skysvd_common.glsl";

/// What was being done when something failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    Read,
    Translate,
    Parse,
    Validate,
    Wgsl,
    Hlsl,
    Msl,
    Glsl,
    Coverage,
}

impl fmt::Display for Phase {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Phase::Read => "read",
            Phase::Translate => "translation to Vulkan GLSL",
            Phase::Parse => "naga GLSL parser",
            Phase::Validate => "naga validator",
            Phase::Wgsl => "naga WGSL writer",
            Phase::Hlsl => "naga HLSL writer",
            Phase::Msl => "naga MSL writer",
            Phase::Glsl => "naga GLSL writer",
            Phase::Coverage => "harness coverage",
        })
    }
}

/// One message, at a file and line of the original source when known.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Diagnostic {
    pub file: Option<String>,
    pub line: Option<u32>,
    pub message: String,
}

/// A failure of one entry shader.
#[derive(Clone, Debug)]
pub struct Error {
    /// The entry file being processed.
    pub entry: String,
    pub phase: Phase,
    pub diagnostics: Vec<Diagnostic>,
}

impl Error {
    pub(crate) fn single(entry: &str, phase: Phase, d: Diagnostic) -> Self {
        Error {
            entry: entry.to_string(),
            phase,
            diagnostics: vec![d],
        }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, d) in self.diagnostics.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            match (&d.file, d.line) {
                (Some(file), Some(line)) => write!(f, "{file}:{line}: ")?,
                (Some(file), None) => write!(f, "{file}: ")?,
                _ => {}
            }
            write!(f, "{} error: {}", self.phase, d.message)?;
            if d.file.as_deref() != Some(self.entry.as_str()) {
                write!(f, " [entry {}]", self.entry)?;
            }
        }
        Ok(())
    }
}

impl std::error::Error for Error {}

/// Several entries' failures.
#[derive(Debug)]
pub struct Failures(pub Vec<Error>);

impl fmt::Display for Failures {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, e) in self.0.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{e}")?;
        }
        Ok(())
    }
}

impl std::error::Error for Failures {}

/// An entry shader.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Entry {
    /// Relative to the repository root, `/` separated.
    pub file: String,
    pub stage: ShaderStage,
    /// Base name of its files in [`GENERATED_DIR`] (None: validated only).
    pub output: Option<String>,
}

/// The entries: `*.vert.glsl` and `*.frag.glsl` anywhere under `shaders/` (but
/// `shaders/generated/`), written out when directly in `shaders/` (the package's entries);
/// then the library harness (written out).
pub fn entries(root: &Path) -> Result<Vec<Entry>, Error> {
    let mut out = Vec::new();
    collect_entries(root, "shaders", &mut out)?;
    out.sort_by(|a, b| {
        (a.file.matches('/').count(), &a.file).cmp(&(b.file.matches('/').count(), &b.file))
    });
    out.push(Entry {
        file: HARNESS.into(),
        stage: ShaderStage::Fragment,
        output: Some(base_name(HARNESS)),
    });
    Ok(out)
}

fn collect_entries(root: &Path, dir: &str, out: &mut Vec<Entry>) -> Result<(), Error> {
    let read_error = |e: std::io::Error| {
        Error::single(
            dir,
            Phase::Read,
            Diagnostic {
                file: Some(dir.to_string()),
                line: None,
                message: format!("cannot list {}: {e}", root.join(dir).display()),
            },
        )
    };
    let mut names: Vec<(String, bool)> = Vec::new();
    for item in std::fs::read_dir(root.join(dir)).map_err(read_error)? {
        let item = item.map_err(read_error)?;
        let is_dir = item.file_type().map_err(read_error)?.is_dir();
        names.push((item.file_name().to_string_lossy().into_owned(), is_dir));
    }
    for (name, is_dir) in names {
        let file = format!("{dir}/{name}");
        if is_dir {
            if file != GENERATED_DIR {
                collect_entries(root, &file, out)?;
            }
            continue;
        }
        let stage = if name.ends_with(".vert.glsl") {
            ShaderStage::Vertex
        } else if name.ends_with(".frag.glsl") {
            ShaderStage::Fragment
        } else {
            continue;
        };
        let output = (dir == "shaders").then(|| base_name(&file));
        out.push(Entry {
            file,
            stage,
            output,
        });
    }
    Ok(())
}

/// `shaders/sky.frag.glsl` → `sky.frag`.
fn base_name(file: &str) -> String {
    let name = file.rsplit('/').next().unwrap_or(file);
    name.strip_suffix(".glsl").unwrap_or(name).to_string()
}

/// Reads, translates, parses and validates one entry, then checks that every backend writes it.
pub fn compile_entry(
    sources: &Sources,
    entry: &Entry,
    defines: &[(String, String)],
) -> Result<Compiled, Error> {
    let lines = sources.assemble(&entry.file)?;
    let translated = translate::translate(&entry.file, &lines, defines)?;
    let compiled = compile::compile(&entry.file, entry.stage, translated)?;
    compiled.wgsl()?;
    compiled.hlsl()?;
    compiled.msl()?;
    compiled.glsl(glsl::Version::Embedded {
        version: 300,
        is_webgl: true,
    })?;
    compiled.glsl(glsl::Version::Desktop(330))?;
    Ok(compiled)
}

/// Library functions (defined in [`LIBRARY`]) that the harness does not reach.
pub fn uncovered_library_functions(harness: &Compiled) -> Vec<String> {
    let reached = harness.reachable_functions();
    harness
        .defined_functions
        .iter()
        .filter(|(name, file)| file == LIBRARY && !reached.contains(name))
        .map(|(name, _)| name.clone())
        .collect()
}

/// A file to write under the repository root.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GeneratedFile {
    /// Relative to the output directory.
    pub name: String,
    pub text: String,
}

/// The result of [`generate`]: every entry compiled, the files of those written out.
#[derive(Debug)]
pub struct Generation {
    pub compiled: Vec<(Entry, Compiled)>,
    pub files: Vec<GeneratedFile>,
}

/// Compiles every entry and makes the generated files. Fails with every entry's errors, and
/// when the harness leaves a library function unreached.
pub fn generate(sources: &Sources, defines: &[(String, String)]) -> Result<Generation, Failures> {
    let list = entries(sources.root()).map_err(|e| Failures(vec![e]))?;
    let mut failures = Vec::new();
    let mut compiled = Vec::new();
    let mut files = Vec::new();
    for entry in list {
        let c = match compile_entry(sources, &entry, defines) {
            Ok(c) => c,
            Err(e) => {
                failures.push(e);
                continue;
            }
        };
        if entry.file == HARNESS {
            let missing = uncovered_library_functions(&c);
            if !missing.is_empty() {
                failures.push(Error::single(
                    &entry.file,
                    Phase::Coverage,
                    Diagnostic {
                        file: Some(entry.file.clone()),
                        line: None,
                        message: format!(
                            "the harness does not call {} of {LIBRARY}: add a case for each",
                            missing.join(", ")
                        ),
                    },
                ));
            }
        }
        if let Some(base) = &entry.output {
            match outputs(&c, base) {
                Ok(f) => files.extend(f),
                Err(e) => failures.push(e),
            }
        }
        compiled.push((entry, c));
    }
    if failures.is_empty() {
        Ok(Generation { compiled, files })
    } else {
        Err(Failures(failures))
    }
}

fn stage_name(stage: ShaderStage) -> &'static str {
    match stage {
        ShaderStage::Vertex => "vertex",
        ShaderStage::Fragment => "fragment",
        _ => "compute",
    }
}

/// The four files of a written-out entry.
fn outputs(c: &Compiled, base: &str) -> Result<Vec<GeneratedFile>, Error> {
    let (hlsl, hlsl_entry) = c.hlsl()?;
    let (msl, msl_entry) = c.msl()?;
    let wgsl = c.wgsl()?;
    let dialect = c.translated.dialect.describe();
    let head = |language: &str, entry_point: &str, slot: &dyn Fn(char, u32) -> String| {
        let mut h = format!(
            "// GENERATED by crates/skysvd-shaders (naga 31) from {} ({dialect}) — do not edit: edit the GLSL\n\
             // and run `cargo run -p skysvd-shaders` (`cargo test -p skysvd-shaders` fails while this is stale).\n\
             // {language}, {} stage, entry point `{entry_point}`.",
            c.entry,
            stage_name(c.stage)
        );
        let slots = c.slots();
        if slots.is_empty() {
            h.push_str(" No resources.\n");
        } else {
            h.push_str(" Resources (GLSL set/binding → here):\n");
            for (r, letter, index) in &slots {
                let what = match &r.kind {
                    ResourceKind::UniformBlock {
                        block,
                        members,
                        size_bytes,
                    } => {
                        let m: Vec<String> =
                            members.iter().map(|(n, at)| format!("{n} @{at}")).collect();
                        format!(
                            "uniform block {block} {{{}}} (std140 byte offsets, {size_bytes} bytes)",
                            m.join(", ")
                        )
                    }
                    ResourceKind::Texture => format!("texture {}", r.name),
                    ResourceKind::Sampler => format!("sampler {}", r.name),
                    ResourceKind::Other => format!("resource {}", r.name),
                };
                h.push_str(&format!(
                    "//   set {} binding {}: {what} → {}\n",
                    r.binding.group,
                    r.binding.binding,
                    slot(*letter, *index)
                ));
            }
            if slots.iter().any(|(r, ..)| r.name.ends_with("_texture")) {
                h.push_str(
                    "// (X_texture is the GLSL's `uniform samplerXX X`, X_sampler its sampler",
                );
                if slots.iter().all(|(_, l, _)| *l != 's') {
                    h.push_str(": texel fetches need none, so none is bound");
                }
                h.push_str(".)\n");
            }
        }
        h.push('\n');
        h
    };
    let hlsl_slot = |l: char, i: u32| format!("register({l}{i})");
    let msl_slot = |l: char, i: u32| match l {
        't' => format!("[[texture({i})]]"),
        's' => format!("[[sampler({i})]]"),
        _ => format!("[[buffer({i})]]"),
    };
    let wgsl_slot = |_: char, _: u32| "the same @group/@binding".to_string();
    Ok(vec![
        GeneratedFile {
            name: format!("{base}.vk.glsl"),
            text: c.translated.text(),
        },
        GeneratedFile {
            name: format!("{base}.wgsl"),
            text: head("WGSL", "main", &wgsl_slot) + &wgsl,
        },
        GeneratedFile {
            name: format!("{base}.hlsl"),
            text: head("HLSL shader model 5.0", &hlsl_entry, &hlsl_slot) + &hlsl,
        },
        GeneratedFile {
            name: format!("{base}.metal"),
            text: head("Metal Shading Language 2.0", &msl_entry, &msl_slot) + &msl,
        },
    ])
}

/// Differences between `files` and the directory `dir`: missing or different files, and
/// files in `dir` that would not be generated. Empty when up to date.
pub fn stale(files: &[GeneratedFile], dir: &Path) -> Vec<String> {
    let mut problems = Vec::new();
    for f in files {
        match std::fs::read_to_string(dir.join(&f.name)) {
            Ok(text) if text == f.text => {}
            Ok(text) => {
                let line = text
                    .lines()
                    .zip(f.text.lines())
                    .position(|(a, b)| a != b)
                    .unwrap_or_else(|| text.lines().count().min(f.text.lines().count()))
                    + 1;
                problems.push(format!(
                    "{} differs from its GLSL (first at line {line})",
                    f.name
                ));
            }
            Err(_) => problems.push(format!("{} is missing", f.name)),
        }
    }
    if let Ok(list) = std::fs::read_dir(dir) {
        let mut extra: Vec<String> = list
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| is_generated_kind(n) && !files.iter().any(|f| &f.name == n))
            .collect();
        extra.sort();
        problems.extend(
            extra
                .into_iter()
                .map(|n| format!("{n} is not generated any more (remove it)")),
        );
    }
    problems
}

/// Whether `name` is one of the kinds of file [`generate`] makes (only those are compared
/// with, or removed from, an output directory).
fn is_generated_kind(name: &str) -> bool {
    [".vk.glsl", ".wgsl", ".hlsl", ".metal"]
        .iter()
        .any(|x| name.ends_with(x))
}

/// Writes `files` into `dir` (created if needed), removing files of the generated kinds
/// there that are not generated any more. Returns the names written or removed.
pub fn write(files: &[GeneratedFile], dir: &Path) -> std::io::Result<Vec<String>> {
    std::fs::create_dir_all(dir)?;
    let mut written = Vec::new();
    for f in files {
        let path = dir.join(&f.name);
        if std::fs::read_to_string(&path).ok().as_deref() != Some(f.text.as_str()) {
            std::fs::write(&path, &f.text)?;
            written.push(f.name.clone());
        }
    }
    for e in std::fs::read_dir(dir)? {
        let e = e?;
        let name = e.file_name().to_string_lossy().into_owned();
        if e.file_type()?.is_file()
            && is_generated_kind(&name)
            && !files.iter().any(|f| f.name == name)
        {
            std::fs::remove_file(e.path())?;
            written.push(format!("{name} (removed)"));
        }
    }
    Ok(written)
}
