//! Reading shader files and resolving their `#include` lines, keeping for every line the file
//! and line it came from (so that errors of the translated text name the real source).

use std::collections::BTreeMap;
use std::path::{Component, Path, PathBuf};

use crate::{Diagnostic, Error, Phase};

/// Where a line of an assembled or translated shader comes from: a file (relative to the
/// repository root, `/` separated) and a 1-based line number.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Origin {
    pub file: String,
    pub line: u32,
}

/// One line of shader text (without its newline) and its origin.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Line {
    pub text: String,
    pub origin: Origin,
}

/// The shader files of a repository, optionally with some files' text replaced in memory
/// (tests build broken variants this way without touching the tree).
#[derive(Clone, Debug)]
pub struct Sources {
    root: PathBuf,
    overrides: BTreeMap<String, String>,
}

impl Sources {
    /// The files under `root` (the repository root: entries are named relative to it).
    pub fn new(root: impl Into<PathBuf>) -> Self {
        Sources {
            root: root.into(),
            overrides: BTreeMap::new(),
        }
    }

    /// The repository root.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Replaces the text of `file` (relative to the root, `/` separated) by `text`.
    pub fn with_override(mut self, file: &str, text: impl Into<String>) -> Self {
        self.overrides.insert(normalize(file), text.into());
        self
    }

    /// The text of `file` (relative to the root).
    pub fn read(&self, file: &str) -> Result<String, Error> {
        if let Some(text) = self.overrides.get(file) {
            return Ok(text.clone());
        }
        std::fs::read_to_string(self.root.join(file)).map_err(|e| {
            Error::single(
                file,
                Phase::Read,
                Diagnostic {
                    file: Some(file.to_string()),
                    line: None,
                    message: format!("cannot read {}: {e}", self.root.join(file).display()),
                },
            )
        })
    }

    /// The lines of `file` with each line `#include "NAME"` (NAME relative to the including
    /// file; the rule of scripts/gen-shaders.mjs) replaced by NAME's lines, recursively.
    pub fn assemble(&self, file: &str) -> Result<Vec<Line>, Error> {
        let mut out = Vec::new();
        self.assemble_into(&normalize(file), &mut Vec::new(), &mut out, file)?;
        Ok(out)
    }

    fn assemble_into(
        &self,
        file: &str,
        stack: &mut Vec<String>,
        out: &mut Vec<Line>,
        entry: &str,
    ) -> Result<(), Error> {
        if stack.iter().any(|f| f == file) {
            return Err(Error::single(
                entry,
                Phase::Read,
                Diagnostic {
                    file: Some(file.to_string()),
                    line: None,
                    message: format!("#include cycle: {} -> {file}", stack.join(" -> ")),
                },
            ));
        }
        let text = self.read(file)?;
        stack.push(file.to_string());
        for (i, raw) in text.lines().enumerate() {
            let line = i as u32 + 1;
            if let Some(name) = include_target(raw) {
                let dir = Path::new(file).parent().unwrap_or(Path::new(""));
                let inner = normalize(&dir.join(name).to_string_lossy());
                self.assemble_into(&inner, stack, out, entry)
                    .map_err(|mut e| {
                        if e.diagnostics.iter().all(|d| d.line.is_none()) {
                            e.diagnostics.push(Diagnostic {
                                file: Some(file.to_string()),
                                line: Some(line),
                                message: format!("included here: {}", raw.trim_end()),
                            });
                        }
                        e
                    })?;
            } else {
                out.push(Line {
                    text: raw.trim_end_matches('\r').to_string(),
                    origin: Origin {
                        file: file.to_string(),
                        line,
                    },
                });
            }
        }
        stack.pop();
        Ok(())
    }
}

/// NAME of a line `#include "NAME"` (at the start of the line, spaces or tabs after it).
fn include_target(line: &str) -> Option<&str> {
    let rest = line.strip_prefix("#include \"")?;
    let end = rest.find('"')?;
    let tail = rest[end + 1..].trim_end_matches('\r');
    (end > 0 && tail.chars().all(|c| c == ' ' || c == '\t')).then(|| &rest[..end])
}

/// `path` with `.` and `..` removed lexically, `/` separated (no file system access: the
/// names must match the override keys and the generated files' headers on every platform).
pub fn normalize(path: &str) -> String {
    let mut parts: Vec<String> = Vec::new();
    for c in Path::new(path).components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                if parts.last().is_some_and(|p| p != "..") {
                    parts.pop();
                } else {
                    parts.push("..".into());
                }
            }
            other => parts.push(other.as_os_str().to_string_lossy().into_owned()),
        }
    }
    parts.join("/")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn include_lines_follow_the_generator_rule() {
        assert_eq!(include_target("#include \"a.glsl\""), Some("a.glsl"));
        assert_eq!(
            include_target("#include \"../a.glsl\" \t"),
            Some("../a.glsl")
        );
        assert_eq!(include_target(" #include \"a.glsl\""), None);
        assert_eq!(include_target("#include \"a.glsl\" // x"), None);
        assert_eq!(include_target("#include <a.glsl>"), None);
    }

    #[test]
    fn normalize_is_lexical() {
        assert_eq!(
            normalize("shaders/desktop/../skysvd_common.glsl"),
            "shaders/skysvd_common.glsl"
        );
        assert_eq!(normalize("./a/./b"), "a/b");
        assert_eq!(normalize("../x"), "../x");
    }

    #[test]
    fn assembly_keeps_origins_and_refuses_cycles() {
        let s = Sources::new("/nonexistent")
            .with_override(
                "d/e.glsl",
                "#version 450\n#include \"l.glsl\"\nvoid main() {}\n",
            )
            .with_override("d/l.glsl", "float f() { return 1.0; }\n");
        let lines = s.assemble("d/e.glsl").unwrap();
        let origins: Vec<_> = lines
            .iter()
            .map(|l| (l.origin.file.as_str(), l.origin.line))
            .collect();
        assert_eq!(origins, [("d/e.glsl", 1), ("d/l.glsl", 1), ("d/e.glsl", 3)]);
        let c = Sources::new("/nonexistent").with_override("c.glsl", "#include \"c.glsl\"\n");
        let e = c.assemble("c.glsl").unwrap_err();
        assert!(e.to_string().contains("#include cycle"), "{e}");
        let missing = Sources::new("/nonexistent")
            .assemble("nope.glsl")
            .unwrap_err();
        assert!(missing.to_string().contains("cannot read"), "{missing}");
    }
}
