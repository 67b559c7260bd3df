//! GLSL ES 3.00 / GLSL 3.30 → Vulkan-style GLSL 4.50, the dialect naga's GLSL frontend reads.
//!
//! The translation is mechanical and line based; it changes only what the dialects disagree on
//! and refuses (with the file and line) anything it does not recognise instead of guessing:
//!
//! * `#version 300 es` and `#version 330 [core]` become `#version 450 core` (sources already
//!   at 440/450/460 are read as they are, includes resolved);
//! * `uniform [precision] samplerX NAME;` becomes a `textureX NAME_texture` and a
//!   `sampler NAME_sampler` (or `samplerShadow`) with bindings, and `#define NAME
//!   samplerX(NAME_texture, NAME_sampler)` (Vulkan GLSL's combined-sampler constructor, so every
//!   use of NAME stays as written; the preprocessor replaces it token by token);
//! * each run of consecutive loose uniforms (`uniform TYPE NAME[N];`, comment and blank lines
//!   between them allowed) becomes one `layout(std140, set = 0, binding = B) uniform
//!   FILE_uniforms { ... };` block whose members keep their names (an anonymous instance: the
//!   code reads them unchanged), named after the file that declares them;
//! * an explicit uniform block without a binding gets `set = 0, binding = B`;
//! * `in`/`out` variables without `layout(location)` get the next free location of their
//!   direction, in declaration order (declare varyings in the same order in both stages);
//! * precision statements for types other than float and int are dropped (Vulkan GLSL has no
//!   default precision for samplers), and `gl_VertexID`/`gl_InstanceID` become
//!   `gl_VertexIndex`/`gl_InstanceIndex`.
//!
//! Bindings count up from 0 in declaration order, all in set 0. Declarations of `in`, `out` and
//! `uniform` variables must fit on one line, one variable per declaration.

use crate::source::{Line, Origin};
use crate::{Diagnostic, Error, Phase};

/// The dialect of a source, from its `#version` line.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dialect {
    /// `#version 300 es` (WebGL2).
    Es300,
    /// `#version 330` / `#version 330 core`.
    Desktop330,
    /// `#version 440`, `450` or `460` (core): read as it is.
    Vulkan,
}

impl Dialect {
    pub fn describe(self) -> &'static str {
        match self {
            Dialect::Es300 => "GLSL ES 3.00",
            Dialect::Desktop330 => "GLSL 3.30",
            Dialect::Vulkan => "Vulkan-style GLSL 4.x",
        }
    }
}

/// A translated shader: Vulkan-style GLSL 4.50 lines with their origins.
#[derive(Clone, Debug)]
pub struct Translated {
    pub dialect: Dialect,
    pub lines: Vec<Line>,
}

impl Translated {
    /// The text naga parses (lines joined with `\n`, a final newline).
    pub fn text(&self) -> String {
        let mut s = String::new();
        for l in &self.lines {
            s.push_str(&l.text);
            s.push('\n');
        }
        s
    }
}

/// Translates the assembled lines of `entry`. `defines` are written as `#define NAME VALUE`
/// after the `#version` line (the translated text is then complete by itself).
pub fn translate(
    entry: &str,
    lines: &[Line],
    defines: &[(String, String)],
) -> Result<Translated, Error> {
    let fail = |origin: &Origin, message: String| {
        Error::single(
            entry,
            Phase::Translate,
            Diagnostic {
                file: Some(origin.file.clone()),
                line: Some(origin.line),
                message,
            },
        )
    };
    let Some(first) = lines.iter().position(|l| !l.text.trim().is_empty()) else {
        return Err(Error::single(
            entry,
            Phase::Translate,
            Diagnostic {
                file: Some(entry.to_string()),
                line: None,
                message: "empty shader".into(),
            },
        ));
    };
    let version_line = &lines[first];
    let dialect = parse_version(&version_line.text).map_err(|m| fail(&version_line.origin, m))?;

    let mut out: Vec<Line> = lines[..first].to_vec();
    let here = |text: String| Line {
        text,
        origin: version_line.origin.clone(),
    };
    out.push(here(match dialect {
        Dialect::Vulkan => version_line.text.clone(),
        _ => "#version 450 core".into(),
    }));
    let what = match dialect {
        Dialect::Vulkan => "assembled (includes resolved)".to_string(),
        d => format!("translated from {}", d.describe()),
    };
    out.push(here(format!(
        "// Vulkan-style GLSL: {entry} {what} by skysvd-shaders; do not edit."
    )));
    for (name, value) in defines {
        out.push(here(format!("#define {name} {value}")));
    }

    let mut t = Translator {
        dialect,
        out,
        in_comment: false,
        braces: 0,
        parens: 0,
        binding: 0,
        locations: [0, 0],
        block: None,
        blocks_per_file: Vec::new(),
    };
    for line in &lines[first + 1..] {
        t.line(line).map_err(|m| fail(&line.origin, m))?;
    }
    t.close_block();
    Ok(Translated {
        dialect,
        lines: t.out,
    })
}

fn parse_version(text: &str) -> Result<Dialect, String> {
    let blank = blank_comments(text, &mut false);
    let words: Vec<&str> = blank.split_whitespace().collect();
    match words.as_slice() {
        ["#version", "300", "es"] => Ok(Dialect::Es300),
        ["#version", "330"] | ["#version", "330", "core"] => Ok(Dialect::Desktop330),
        ["#version", "440" | "450" | "460"] | ["#version", "440" | "450" | "460", "core"] => {
            Ok(Dialect::Vulkan)
        }
        _ => Err(format!(
            "unsupported first line `{}`: skysvd-shaders translates `#version 300 es` and `#version 330 [core]`, and reads Vulkan-style `#version 440|450|460 [core]` as it is",
            text.trim()
        )),
    }
}

struct OpenBlock {
    /// Index in `out` of the block's header line.
    header: usize,
    /// Comment and blank lines seen after the last member (placed after the closing brace
    /// if no member follows).
    pending: Vec<Line>,
    last_origin: Origin,
}

struct Translator {
    dialect: Dialect,
    out: Vec<Line>,
    in_comment: bool,
    braces: i32,
    parens: i32,
    binding: u32,
    /// Next free location of inputs [0] and outputs [1].
    locations: [u32; 2],
    block: Option<OpenBlock>,
    blocks_per_file: Vec<(String, u32)>,
}

impl Translator {
    fn line(&mut self, line: &Line) -> Result<(), String> {
        let blank = blank_comments(&line.text, &mut self.in_comment);
        let top_level = self.braces == 0 && self.parens == 0;
        self.track_depth(&blank);
        if self.dialect == Dialect::Vulkan {
            self.out.push(line.clone());
            return Ok(());
        }
        let code = blank.trim();
        if code.is_empty() {
            match &mut self.block {
                Some(b) => b.pending.push(line.clone()),
                None => self.out.push(line.clone()),
            }
            return Ok(());
        }
        let tokens = tokenize(&blank);
        if code.starts_with('#') {
            if tokens.get(1).is_some_and(|t| t.text == "version") {
                return Err("a second #version line".into());
            }
            self.close_block();
            self.out.push(line.clone());
            return Ok(());
        }
        if !top_level {
            self.close_block();
            self.push_code(line, &blank);
            return Ok(());
        }
        if tokens[0].text == "precision" {
            self.close_block();
            let ty = tokens.get(2).map(|t| t.text.as_str()).unwrap_or("");
            if ty == "float" || ty == "int" {
                self.out.push(line.clone());
            } else {
                // Vulkan GLSL has no default precision for opaque types: keep the comment only.
                let end = tokens.last().map(|t| t.end).unwrap_or(0);
                self.out.push(Line {
                    text: format!(
                        "// (precision statement for {ty} dropped){}",
                        &line.text[end..]
                    ),
                    origin: line.origin.clone(),
                });
            }
            return Ok(());
        }
        match parse_declaration(&tokens)? {
            None => {
                self.close_block();
                self.push_code(line, &blank);
            }
            Some(decl) => self.declaration(line, &tokens, decl)?,
        }
        Ok(())
    }

    fn track_depth(&mut self, blank: &str) {
        for c in blank.chars() {
            match c {
                '{' => self.braces += 1,
                '}' => self.braces -= 1,
                '(' => self.parens += 1,
                ')' => self.parens -= 1,
                _ => {}
            }
        }
    }

    /// A line of ordinary code, with gl_VertexID/gl_InstanceID renamed.
    fn push_code(&mut self, line: &Line, blank: &str) {
        let mut text = String::new();
        let mut last = 0;
        for t in tokenize(blank) {
            let renamed = match t.text.as_str() {
                "gl_VertexID" => "gl_VertexIndex",
                "gl_InstanceID" => "gl_InstanceIndex",
                _ => continue,
            };
            text.push_str(&line.text[last..t.start]);
            text.push_str(renamed);
            last = t.end;
        }
        text.push_str(&line.text[last..]);
        self.out.push(Line {
            text,
            origin: line.origin.clone(),
        });
    }

    fn next_binding(&mut self) -> u32 {
        self.binding += 1;
        self.binding - 1
    }

    fn declaration(&mut self, line: &Line, tokens: &[Token], d: Declaration) -> Result<(), String> {
        let rest = &line.text[d.end..]; // after the `;` or `{`: the line's comment
        let from = |i: usize| &line.text[tokens[i].start..d.end];
        match d.storage {
            Storage::Uniform if d.block => {
                self.close_block();
                let b = self.next_binding();
                let text = match &d.layout {
                    Some(l) if has_key(&l.inner, "binding") => line.text.clone(),
                    Some(l) => format!(
                        "{}layout({}, set = 0, binding = {b}){}",
                        &line.text[..l.start],
                        l.inner.trim(),
                        &line.text[l.end..]
                    ),
                    None => format!(
                        "{}layout(std140, set = 0, binding = {b}) {}",
                        &line.text[..tokens[0].start],
                        &line.text[tokens[0].start..]
                    ),
                };
                self.out.push(Line {
                    text,
                    origin: line.origin.clone(),
                });
            }
            Storage::Uniform if is_sampler(&tokens[d.ty].text) => {
                self.close_block();
                if d.layout.is_some() {
                    return Err("a layout qualifier on a sampler uniform is not translated: remove it (bindings are assigned in declaration order)".into());
                }
                if d.array.is_some() {
                    return Err("arrays of samplers are not translated".into());
                }
                let ty = &tokens[d.ty].text;
                let name = &tokens[d.name].text;
                let (texture_ty, sampler_ty) = split_sampler(ty);
                let (bt, bs) = (self.next_binding(), self.next_binding());
                let indent = &line.text[..tokens[0].start];
                self.out.push(Line {
                    text: format!(
                        "{indent}layout(set = 0, binding = {bt}) uniform {texture_ty} {name}_texture; layout(set = 0, binding = {bs}) uniform {sampler_ty} {name}_sampler;{rest}"
                    ),
                    origin: line.origin.clone(),
                });
                self.out.push(Line {
                    text: format!("#define {name} {ty}({name}_texture, {name}_sampler)"),
                    origin: line.origin.clone(),
                });
            }
            Storage::Uniform => {
                if d.layout.is_some() {
                    return Err("a layout qualifier on a loose uniform is not translated".into());
                }
                if self.block.is_none() {
                    let b = self.next_binding();
                    let name = self.block_name(&line.origin.file);
                    self.block = Some(OpenBlock {
                        header: self.out.len(),
                        pending: Vec::new(),
                        last_origin: line.origin.clone(),
                    });
                    self.out.push(Line {
                        text: format!("layout(std140, set = 0, binding = {b}) uniform {name} {{"),
                        origin: line.origin.clone(),
                    });
                }
                let block = self.block.as_mut().expect("open block");
                let pending = std::mem::take(&mut block.pending);
                block.last_origin = line.origin.clone();
                self.out.extend(pending);
                self.out.push(Line {
                    text: format!("  {}{rest}", from(d.ty)),
                    origin: line.origin.clone(),
                });
            }
            Storage::In | Storage::Out => {
                self.close_block();
                if d.block {
                    return Err("interface blocks (in/out { ... }) are not translated".into());
                }
                let dir = usize::from(d.storage == Storage::Out);
                let count = location_count(&tokens[d.ty].text, d.array.as_deref())?;
                let text = match &d.layout {
                    Some(l) if has_key(&l.inner, "location") => {
                        let at = key_value(&l.inner, "location").ok_or_else(|| {
                            format!("cannot read the location in layout({})", l.inner)
                        })?;
                        self.locations[dir] = self.locations[dir].max(at + count);
                        line.text.clone()
                    }
                    Some(l) => {
                        let at = self.locations[dir];
                        self.locations[dir] += count;
                        format!(
                            "{}layout(location = {at}, {}){}",
                            &line.text[..l.start],
                            l.inner.trim(),
                            &line.text[l.end..]
                        )
                    }
                    None => {
                        let at = self.locations[dir];
                        self.locations[dir] += count;
                        format!(
                            "{}layout(location = {at}) {}",
                            &line.text[..tokens[0].start],
                            &line.text[tokens[0].start..]
                        )
                    }
                };
                self.out.push(Line {
                    text,
                    origin: line.origin.clone(),
                });
            }
        }
        Ok(())
    }

    fn block_name(&mut self, file: &str) -> String {
        let stem = file.rsplit('/').next().unwrap_or(file);
        let stem = stem.strip_suffix(".glsl").unwrap_or(stem);
        let base: String = stem
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
            .collect();
        let n = match self.blocks_per_file.iter_mut().find(|(f, _)| f == file) {
            Some((_, n)) => {
                *n += 1;
                *n
            }
            None => {
                self.blocks_per_file.push((file.to_string(), 0));
                0
            }
        };
        if n == 0 {
            format!("{base}_uniforms")
        } else {
            format!("{base}_uniforms_{n}")
        }
    }

    fn close_block(&mut self) {
        if let Some(b) = self.block.take() {
            debug_assert!(b.header < self.out.len());
            self.out.push(Line {
                text: "};".into(),
                origin: b.last_origin,
            });
            self.out.extend(b.pending);
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Storage {
    In,
    Out,
    Uniform,
}

struct Layout {
    /// Byte range of `layout(...)` in the line.
    start: usize,
    end: usize,
    inner: String,
}

struct Declaration {
    layout: Option<Layout>,
    storage: Storage,
    /// Token index of the type (or of the block name).
    ty: usize,
    /// Token index of the variable name (unused for blocks).
    name: usize,
    array: Option<String>,
    block: bool,
    /// Byte offset just after the final `;` or `{`.
    end: usize,
}

const QUALIFIERS: &[&str] = &[
    "flat",
    "smooth",
    "noperspective",
    "centroid",
    "invariant",
    "highp",
    "mediump",
    "lowp",
];

/// The declaration of an `in`, `out` or `uniform` variable on one line (None: not one).
fn parse_declaration(tokens: &[Token]) -> Result<Option<Declaration>, String> {
    let mut i = 0;
    let mut layout = None;
    if tokens[0].text == "layout" {
        if tokens.get(1).map(|t| t.text.as_str()) != Some("(") {
            return Err("`layout` without `(`".into());
        }
        let close = tokens
            .iter()
            .position(|t| t.text == ")")
            .ok_or("layout qualifier not closed on its line")?;
        let inner: Vec<&str> = tokens[2..close].iter().map(|t| t.text.as_str()).collect();
        layout = Some(Layout {
            start: tokens[0].start,
            end: tokens[close].end,
            inner: inner.join(" ").replace(" ,", ","),
        });
        i = close + 1;
    }
    let mut storage = None;
    while let Some(t) = tokens.get(i) {
        match t.text.as_str() {
            "in" => storage = Some(Storage::In),
            "out" => storage = Some(Storage::Out),
            "uniform" => storage = Some(Storage::Uniform),
            "inout" | "buffer" | "attribute" | "varying" | "shared" => {
                return Err(format!("`{}` declarations are not translated", t.text))
            }
            q if QUALIFIERS.contains(&q) => {}
            _ => break,
        }
        i += 1;
    }
    let Some(storage) = storage else {
        if layout.is_some() {
            // e.g. `layout(early_fragment_tests) in;` has its storage; anything else is unknown.
            return Err(
                "a layout qualifier on something other than in/out/uniform is not translated"
                    .into(),
            );
        }
        return Ok(None);
    };
    let ty = i;
    let Some(t) = tokens.get(ty).filter(|t| is_ident(&t.text)) else {
        return Err(
            "expected a type after the qualifiers (declarations must fit on one line)".into(),
        );
    };
    if t.text == "struct" {
        return Err("struct definitions inside uniform/in/out declarations are not translated: define the struct first".into());
    }
    let last = tokens.last().expect("non-empty");
    if tokens.get(ty + 1).is_some_and(|t| t.text == "{") {
        if ty + 2 != tokens.len() {
            return Err("a block's `{` must end its declaration line".into());
        }
        return Ok(Some(Declaration {
            layout,
            storage,
            ty,
            name: ty,
            array: None,
            block: true,
            end: last.end,
        }));
    }
    let name = ty + 1;
    if !tokens.get(name).is_some_and(|t| is_ident(&t.text)) {
        return Err(
            "expected a variable name after the type (declarations must fit on one line)".into(),
        );
    }
    let mut j = name + 1;
    let mut array = None;
    if tokens.get(j).is_some_and(|t| t.text == "[") {
        let close = tokens[j..]
            .iter()
            .position(|t| t.text == "]")
            .map(|p| p + j)
            .ok_or("array size not closed on its line")?;
        array = Some(
            tokens[j + 1..close]
                .iter()
                .map(|t| t.text.as_str())
                .collect::<Vec<_>>()
                .join(" "),
        );
        j = close + 1;
    }
    match tokens.get(j).map(|t| t.text.as_str()) {
        Some(";") if j + 1 == tokens.len() => {}
        Some(",") => {
            return Err("one variable per declaration, please (split `a, b` into two lines)".into())
        }
        Some("=") => {
            return Err("initialised in/out/uniform declarations are not translated".into())
        }
        Some(";") => return Err("one declaration per line, please".into()),
        _ => return Err("the declaration must end with `;` on its line".into()),
    }
    Ok(Some(Declaration {
        layout,
        storage,
        ty,
        name,
        array,
        block: false,
        end: tokens[j].end,
    }))
}

fn is_ident(s: &str) -> bool {
    s.chars()
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
}

fn is_sampler(ty: &str) -> bool {
    let t = ty.strip_prefix(['i', 'u']).unwrap_or(ty);
    t.len() > "sampler".len() && t.starts_with("sampler")
}

/// (texture type, sampler type) of a combined sampler type: sampler2D → (texture2D, sampler),
/// usampler2DArray → (utexture2DArray, sampler), sampler2DShadow → (texture2D, samplerShadow).
fn split_sampler(ty: &str) -> (String, &'static str) {
    let (prefix, t) = match ty.strip_prefix(['i', 'u']) {
        Some(t) => (&ty[..1], t),
        None => ("", ty),
    };
    let dim = &t["sampler".len()..];
    match dim.strip_suffix("Shadow") {
        Some(d) => (format!("{prefix}texture{d}"), "samplerShadow"),
        None => (format!("{prefix}texture{dim}"), "sampler"),
    }
}

/// Locations taken by an interface variable: matN and matNxM take N, arrays multiply.
fn location_count(ty: &str, array: Option<&str>) -> Result<u32, String> {
    let columns = match ty.strip_prefix("mat").or_else(|| ty.strip_prefix("dmat")) {
        Some(m) => m[..1]
            .parse::<u32>()
            .map_err(|_| format!("unknown matrix type {ty}"))?,
        None => 1,
    };
    let elements = match array {
        None => 1,
        Some(n) => n.trim().parse::<u32>().map_err(|_| {
            format!("the array size `{n}` of an in/out variable must be a literal here (its locations are counted)")
        })?,
    };
    Ok(columns * elements)
}

fn has_key(layout: &str, key: &str) -> bool {
    layout
        .split(',')
        .any(|p| p.split('=').next().map(str::trim) == Some(key))
}

fn key_value(layout: &str, key: &str) -> Option<u32> {
    layout.split(',').find_map(|p| {
        let mut kv = p.split('=');
        (kv.next()?.trim() == key).then_some(())?;
        kv.next()?.trim().parse().ok()
    })
}

/// `line` with the characters of its comments replaced by spaces (same byte length, so
/// positions in the result are positions in the line). `in_comment`: inside a `/* */` comment
/// at the start; updated for the next line.
pub(crate) fn blank_comments(line: &str, in_comment: &mut bool) -> String {
    let bytes = line.as_bytes();
    let mut out = bytes.to_vec();
    let mut i = 0;
    while i < bytes.len() {
        if *in_comment {
            if bytes[i] == b'*' && bytes.get(i + 1) == Some(&b'/') {
                out[i] = b' ';
                out[i + 1] = b' ';
                *in_comment = false;
                i += 2;
                continue;
            }
            out[i] = b' ';
            i += 1;
        } else if bytes[i] == b'/' && bytes.get(i + 1) == Some(&b'/') {
            for b in &mut out[i..] {
                *b = b' ';
            }
            break;
        } else if bytes[i] == b'/' && bytes.get(i + 1) == Some(&b'*') {
            out[i] = b' ';
            out[i + 1] = b' ';
            *in_comment = true;
            i += 2;
        } else {
            i += 1;
        }
    }
    // Multi-byte characters inside comments became spaces byte by byte; outside comments the
    // bytes are unchanged, so the result is valid UTF-8 again.
    String::from_utf8(out).unwrap_or_else(|e| {
        String::from_utf8_lossy(e.as_bytes())
            .chars()
            .map(|c| if c == '\u{fffd}' { ' ' } else { c })
            .collect()
    })
}

#[derive(Clone, Debug)]
pub(crate) struct Token {
    pub text: String,
    pub start: usize,
    pub end: usize,
}

/// Identifiers, numbers and single punctuation characters of comment-free code.
pub(crate) fn tokenize(code: &str) -> Vec<Token> {
    let bytes = code.as_bytes();
    let mut tokens = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        let c = bytes[i];
        if c.is_ascii_whitespace() {
            i += 1;
            continue;
        }
        let start = i;
        if c.is_ascii_alphanumeric() || c == b'_' {
            while i < bytes.len()
                && (bytes[i].is_ascii_alphanumeric()
                    || bytes[i] == b'_'
                    || (c.is_ascii_digit() && bytes[i] == b'.'))
            {
                i += 1;
            }
        } else {
            i += code[i..].chars().next().map_or(1, char::len_utf8);
        }
        tokens.push(Token {
            text: code[start..i].to_string(),
            start,
            end: i,
        });
    }
    tokens
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lines(text: &str) -> Vec<Line> {
        text.lines()
            .enumerate()
            .map(|(i, t)| Line {
                text: t.to_string(),
                origin: Origin {
                    file: "x/e.frag.glsl".into(),
                    line: i as u32 + 1,
                },
            })
            .collect()
    }

    fn run(text: &str) -> Result<String, Error> {
        translate("x/e.frag.glsl", &lines(text), &[]).map(|t| t.text())
    }

    #[test]
    fn es_entry_is_translated() {
        let src = "#version 300 es\nprecision highp float;\nprecision highp sampler2DArray; // x\nuniform highp sampler2D u_map; // the map\nuniform float u_a;   // a\n\n// about b\nuniform vec4 u_b[N];\nvec4 f() { return texelFetch(u_map, ivec2(0), 0) * u_a; }\nin vec2 v_uv;\nin mat3 v_m;\nin float v_f;\nout vec4 o_color;\nvoid main() { int i = gl_VertexID; o_color = f() + u_b[0]; }\n";
        let t = run(src).unwrap();
        let expected = [
            "#version 450 core",
            "// Vulkan-style GLSL: x/e.frag.glsl translated from GLSL ES 3.00 by skysvd-shaders; do not edit.",
            "precision highp float;",
            "// (precision statement for sampler2DArray dropped) // x",
            "layout(set = 0, binding = 0) uniform texture2D u_map_texture; layout(set = 0, binding = 1) uniform sampler u_map_sampler; // the map",
            "#define u_map sampler2D(u_map_texture, u_map_sampler)",
            "layout(std140, set = 0, binding = 2) uniform e_frag_uniforms {",
            "  float u_a;   // a",
            "",
            "// about b",
            "  vec4 u_b[N];",
            "};",
            "vec4 f() { return texelFetch(u_map, ivec2(0), 0) * u_a; }",
            "layout(location = 0) in vec2 v_uv;",
            "layout(location = 1) in mat3 v_m;",
            "layout(location = 4) in float v_f;",
            "layout(location = 0) out vec4 o_color;",
            "void main() { int i = gl_VertexIndex; o_color = f() + u_b[0]; }",
            "",
        ]
        .join("\n");
        assert_eq!(t, expected);
    }

    #[test]
    fn explicit_layouts_and_blocks_keep_their_numbers() {
        let src = "#version 330 core\nlayout(location = 2) out vec4 a;\nout vec4 b;\nlayout(std140) uniform P {\n  float x;\n};\nuniform Q {\n  float y;\n} q;\n";
        let t = run(src).unwrap();
        assert!(
            t.contains("layout(location = 2) out vec4 a;\nlayout(location = 3) out vec4 b;\n"),
            "{t}"
        );
        assert!(
            t.contains("layout(std140, set = 0, binding = 0) uniform P {\n"),
            "{t}"
        );
        assert!(
            t.contains("layout(std140, set = 0, binding = 1) uniform Q {\n"),
            "{t}"
        );
    }

    #[test]
    fn vulkan_sources_pass_through() {
        let src = "#version 450\nlayout(set = 0, binding = 0) uniform P { float x; };\nlayout(location = 0) out vec4 o;\nvoid main() { o = vec4(x); }\n";
        let t = translate("x/e.frag.glsl", &lines(src), &[("N".into(), "3".into())]).unwrap();
        assert_eq!(t.dialect, Dialect::Vulkan);
        let text = t.text();
        assert!(
            text.starts_with("#version 450\n// Vulkan-style GLSL: x/e.frag.glsl assembled"),
            "{text}"
        );
        assert!(
            text.contains("#define N 3\nlayout(set = 0, binding = 0) uniform P { float x; };\n"),
            "{text}"
        );
    }

    #[test]
    fn multi_line_function_parameters_are_not_declarations() {
        let src =
            "#version 300 es\nvoid f(in float a,\n       out float b) { b = a; }\nvoid main() {}\n";
        let t = run(src).unwrap();
        assert!(t.contains("       out float b) { b = a; }"), "{t}");
    }

    #[test]
    fn unsupported_forms_are_refused_with_their_line() {
        for (src, line, needle) in [
            ("#version 100\n", 1, "unsupported first line"),
            (
                "#version 300 es\nuniform float a, b;\n",
                2,
                "one variable per declaration",
            ),
            (
                "#version 300 es\nuniform float a =\n  1.0;\n",
                2,
                "initialised",
            ),
            (
                "#version 300 es\nuniform float a\n  ;\n",
                2,
                "must end with `;`",
            ),
            ("#version 300 es\nout vec4\n  o;\n", 2, "variable name"),
            (
                "#version 300 es\nuniform sampler2D s[2];\n",
                2,
                "arrays of samplers",
            ),
            ("#version 300 es\nin vec4 a[N];\n", 2, "must be a literal"),
            ("#version 300 es\nbuffer B { float x; };\n", 2, "`buffer`"),
            (
                "#version 300 es\n/* c */ #version 300 es\n",
                2,
                "second #version",
            ),
        ] {
            let e = run(src).unwrap_err();
            let d = &e.diagnostics[0];
            assert_eq!(d.line, Some(line), "{src}: {e}");
            assert_eq!(d.file.as_deref(), Some("x/e.frag.glsl"));
            assert!(d.message.contains(needle), "{src}: {e}");
        }
    }

    #[test]
    fn comments_are_blanked_in_place() {
        let mut c = false;
        let b = blank_comments("a /* b */ c // d", &mut c);
        assert_eq!(b, "a         c     ");
        assert!(!c);
        let b = blank_comments("x /* open", &mut c);
        assert_eq!(b, "x        ");
        assert!(c);
        let b = blank_comments("still */ y — é", &mut c);
        assert_eq!(b, "         y — é");
        assert!(!c);
    }
}
