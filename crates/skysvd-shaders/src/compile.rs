//! naga: parse the translated GLSL, validate the module, and write it with the backends.

use std::collections::BTreeMap;
use std::error::Error as _;

use naga::back::{glsl, hlsl, msl, wgsl};
use naga::valid::{Capabilities, ModuleInfo, ValidationFlags, Validator};
use naga::{AddressSpace, Module, ResourceBinding, ShaderStage, Span, TypeInner};

use crate::source::Origin;
use crate::translate::Translated;
use crate::{Diagnostic, Error, Phase};

/// The capabilities the shaders may use: none beyond the baseline, so that every target
/// (WebGPU, D3D11, Metal, GL) can run them. A shader that needs more fails validation.
pub const CAPABILITIES: Capabilities = Capabilities::empty();

/// A validated shader: its translated text, the naga module (unused functions and resources
/// removed) and its validation info.
#[derive(Debug)]
pub struct Compiled {
    /// The entry file, relative to the repository root.
    pub entry: String,
    pub stage: ShaderStage,
    pub translated: Translated,
    /// Names of every function defined (before dead-code removal), with their source file.
    pub defined_functions: Vec<(String, String)>,
    /// The module with only what the entry point reaches (naga::compact).
    pub module: Module,
    pub info: ModuleInfo,
}

/// One resource of a module: its binding, GLSL name and kind.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Resource {
    pub binding: ResourceBinding,
    pub name: String,
    pub kind: ResourceKind,
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ResourceKind {
    /// A uniform block: its type name, its members' names and byte offsets (std140), its size.
    UniformBlock {
        block: String,
        members: Vec<(String, u32)>,
        size_bytes: u32,
    },
    Texture,
    Sampler,
    Other,
}

/// Parses and validates `translated` (the text of `entry` for `stage`).
pub fn compile(entry: &str, stage: ShaderStage, translated: Translated) -> Result<Compiled, Error> {
    let text = translated.text();
    let origin_of = |span: Span| -> Option<(Origin, String)> {
        if !span.is_defined() {
            return None;
        }
        let loc = span.location(&text);
        let line = translated.lines.get(loc.line_number as usize - 1)?;
        Some((line.origin.clone(), line.text.clone()))
    };
    let diagnostic = |span: Span, message: String| match origin_of(span) {
        Some((o, code)) => Diagnostic {
            file: Some(o.file),
            line: Some(o.line),
            message: format!("{message}\n    | {}", code.trim()),
        },
        None => Diagnostic {
            file: Some(entry.to_string()),
            line: None,
            message,
        },
    };

    let options = naga::front::glsl::Options::from(stage);
    let parsed = guard(entry, Phase::Parse, || {
        Ok(naga::front::glsl::Frontend::default().parse(&options, &text))
    })?;
    let mut module = parsed.map_err(|e| Error {
        entry: entry.to_string(),
        phase: Phase::Parse,
        diagnostics: e
            .errors
            .iter()
            .map(|err| diagnostic(err.meta, err.kind.to_string()))
            .collect(),
    })?;

    let validated = guard(entry, Phase::Validate, || {
        Ok(Validator::new(ValidationFlags::all(), CAPABILITIES).validate(&module))
    })?;
    validated.map_err(|e| {
        let mut message = e.as_inner().to_string();
        let mut source = e.as_inner().source();
        while let Some(s) = source {
            message.push_str(": ");
            message.push_str(&s.to_string());
            source = s.source();
        }
        let mut diagnostics = Vec::new();
        let mut spans = e.spans().filter(|(s, _)| s.is_defined()).peekable();
        if spans.peek().is_none() {
            diagnostics.push(diagnostic(Span::default(), message));
        } else {
            for (i, (span, label)) in spans.enumerate() {
                let m = if i == 0 {
                    format!("{message} ({label})")
                } else {
                    format!("note: {label}")
                };
                diagnostics.push(diagnostic(*span, m));
            }
        }
        Error {
            entry: entry.to_string(),
            phase: Phase::Validate,
            diagnostics,
        }
    })?;

    let defined_functions = module
        .functions
        .iter()
        .map(|(h, f)| {
            let file = origin_of(module.functions.get_span(h))
                .map(|(o, _)| o.file)
                .unwrap_or_default();
            (f.name.clone().unwrap_or_default(), file)
        })
        .collect();

    let info = guard(entry, Phase::Validate, || {
        naga::compact::compact(&mut module, naga::compact::KeepUnused::No);
        Validator::new(ValidationFlags::all(), CAPABILITIES)
            .validate(&module)
            .map_err(|e| {
                format!("the module without its unused parts fails validation (a naga bug?): {e}")
            })
    })?;
    Ok(Compiled {
        entry: entry.to_string(),
        stage,
        translated,
        defined_functions,
        module,
        info,
    })
}

impl Compiled {
    /// Names of the functions the entry point reaches (after dead-code removal).
    pub fn reachable_functions(&self) -> Vec<String> {
        self.module
            .functions
            .iter()
            .filter_map(|(_, f)| f.name.clone())
            .collect()
    }

    /// The resources (globals with a binding) in binding order.
    pub fn resources(&self) -> Vec<Resource> {
        let mut out: Vec<Resource> = self
            .module
            .global_variables
            .iter()
            .filter_map(|(_, g)| {
                let binding = g.binding?;
                let ty = &self.module.types[g.ty];
                let kind = match (&g.space, &ty.inner) {
                    (AddressSpace::Uniform, TypeInner::Struct { members, span }) => {
                        ResourceKind::UniformBlock {
                            block: ty.name.clone().unwrap_or_default(),
                            members: members
                                .iter()
                                .map(|m| (m.name.clone().unwrap_or_default(), m.offset))
                                .collect(),
                            size_bytes: *span,
                        }
                    }
                    (_, TypeInner::Image { .. }) => ResourceKind::Texture,
                    (_, TypeInner::Sampler { .. }) => ResourceKind::Sampler,
                    _ => ResourceKind::Other,
                };
                Some(Resource {
                    binding,
                    name: g.name.clone().unwrap_or_default(),
                    kind,
                })
            })
            .collect();
        out.sort_by_key(|r| (r.binding.group, r.binding.binding));
        out
    }

    /// Register/slot numbers for the HLSL and MSL writers: per kind in binding order, from 0
    /// (uniform blocks b0.. / buffer(0).., textures t0.. / texture(0).., samplers s0.. /
    /// sampler(0)..). Returns (binding, kind letter, index) for the headers.
    pub fn slots(&self) -> Vec<(Resource, char, u32)> {
        let mut next: BTreeMap<char, u32> = BTreeMap::new();
        self.resources()
            .into_iter()
            .map(|r| {
                let letter = match r.kind {
                    ResourceKind::UniformBlock { .. } | ResourceKind::Other => 'b',
                    ResourceKind::Texture => 't',
                    ResourceKind::Sampler => 's',
                };
                let n = next.entry(letter).or_insert(0);
                *n += 1;
                (r, letter, *n - 1)
            })
            .collect()
    }

    fn backend_error(&self, phase: Phase, message: String) -> Error {
        entry_error(&self.entry, phase, message)
    }

    /// WGSL.
    pub fn wgsl(&self) -> Result<String, Error> {
        guard(&self.entry, Phase::Wgsl, || {
            wgsl::write_string(&self.module, &self.info, wgsl::WriterFlags::empty())
                .map_err(|e| e.to_string())
        })
    }

    /// HLSL, shader model 5.0 (D3D11 and D3D12), registers from [`Compiled::slots`]; and the
    /// entry point's name.
    pub fn hlsl(&self) -> Result<(String, String), Error> {
        let mut binding_map = hlsl::BindingMap::new();
        for (r, _, index) in self.slots() {
            binding_map.insert(
                r.binding,
                hlsl::BindTarget {
                    space: r.binding.group as u8,
                    register: index,
                    ..Default::default()
                },
            );
        }
        // naga routes samplers through a heap (`nagaSamplerHeap`, s0.. in space 0) indexed by a
        // per-group StructuredBuffer<uint>: bind that buffer to the t register after the textures.
        let mut sampler_buffer_binding_map = hlsl::SamplerIndexBufferBindingMap::new();
        let textures = self.slots().iter().filter(|(_, l, _)| *l == 't').count() as u32;
        for (r, letter, _) in self.slots() {
            if letter == 's' {
                sampler_buffer_binding_map.insert(
                    hlsl::SamplerIndexBufferKey {
                        group: r.binding.group,
                    },
                    hlsl::BindTarget {
                        space: r.binding.group as u8,
                        register: textures,
                        ..Default::default()
                    },
                );
            }
        }
        let options = hlsl::Options {
            shader_model: hlsl::ShaderModel::V5_0,
            binding_map,
            sampler_buffer_binding_map,
            fake_missing_bindings: false,
            ..Default::default()
        };
        let mut out = String::new();
        let reflection = guard(&self.entry, Phase::Hlsl, || {
            hlsl::Writer::new(&mut out, &options, &hlsl::PipelineOptions::default())
                .write(&self.module, &self.info, None)
                .map_err(|e| e.to_string())
        })?;
        let name = entry_name(reflection.entry_point_names)
            .map_err(|m| self.backend_error(Phase::Hlsl, m))?;
        Ok((out, name))
    }

    /// Metal Shading Language 2.0, buffer/texture/sampler slots from [`Compiled::slots`];
    /// and the entry point's name.
    pub fn msl(&self) -> Result<(String, String), Error> {
        let mut resources = msl::BindingMap::new();
        for (r, letter, index) in self.slots() {
            let slot = index as u8;
            let target = match letter {
                't' => msl::BindTarget {
                    texture: Some(slot),
                    ..Default::default()
                },
                's' => msl::BindTarget {
                    sampler: Some(msl::BindSamplerTarget::Resource(slot)),
                    ..Default::default()
                },
                _ => msl::BindTarget {
                    buffer: Some(slot),
                    ..Default::default()
                },
            };
            resources.insert(r.binding, target);
        }
        let mut per_entry_point_map = msl::EntryPointResourceMap::new();
        for ep in &self.module.entry_points {
            per_entry_point_map.insert(
                ep.name.clone(),
                msl::EntryPointResources {
                    resources: resources.clone(),
                    ..Default::default()
                },
            );
        }
        let options = msl::Options {
            lang_version: (2, 0),
            per_entry_point_map,
            fake_missing_bindings: false,
            ..Default::default()
        };
        let (out, info) = guard(&self.entry, Phase::Msl, || {
            msl::write_string(
                &self.module,
                &self.info,
                &options,
                &msl::PipelineOptions::default(),
            )
            .map_err(|e| e.to_string())
        })?;
        let name =
            entry_name(info.entry_point_names).map_err(|m| self.backend_error(Phase::Msl, m))?;
        Ok((out, name))
    }

    /// GLSL from the module (`version`: e.g. GLSL ES 3.00 or 3.30 core). Not written to files
    /// (the GLSL of shaders/ is the source); used to check that naga can write the module back.
    pub fn glsl(&self, version: glsl::Version) -> Result<String, Error> {
        let options = glsl::Options {
            version,
            writer_flags: glsl::WriterFlags::empty(),
            ..Default::default()
        };
        let pipeline = glsl::PipelineOptions {
            shader_stage: self.stage,
            entry_point: "main".into(),
            multiview: None,
        };
        let mut out = String::new();
        guard(&self.entry, Phase::Glsl, || {
            glsl::Writer::new(
                &mut out,
                &self.module,
                &self.info,
                &options,
                &pipeline,
                naga::proc::BoundsCheckPolicies::default(),
            )
            .and_then(|mut w| w.write())
            .map_err(|e| e.to_string())
        })?;
        Ok(out)
    }
}

fn entry_error(entry: &str, phase: Phase, message: String) -> Error {
    Error::single(
        entry,
        phase,
        Diagnostic {
            file: Some(entry.to_string()),
            line: None,
            message,
        },
    )
}

/// Runs a naga step, turning its errors and its panics (naga has internal `unreachable!`s)
/// into an [`Error`] of `entry`.
fn guard<T>(entry: &str, phase: Phase, f: impl FnOnce() -> Result<T, String>) -> Result<T, Error> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(m)) => Err(entry_error(entry, phase, m)),
        Err(panic) => {
            let m = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            Err(entry_error(entry, phase, format!("naga panicked: {m}")))
        }
    }
}

fn entry_name<E: std::fmt::Display>(names: Vec<Result<String, E>>) -> Result<String, String> {
    match names.into_iter().next() {
        Some(Ok(n)) => Ok(n),
        Some(Err(e)) => Err(format!("entry point: {e}")),
        None => Err("the module has no entry point".into()),
    }
}
