//! The binary container shared by `.skytable` and `.skysvd` files (docs/formats.md):
//!
//! | bytes        | content                                                             |
//! |--------------|---------------------------------------------------------------------|
//! | 0..8         | magic (8 ASCII bytes)                                               |
//! | 8..12        | u32 LE format version                                               |
//! | 12..16       | u32 LE header length H (16 + H is a multiple of 16)                 |
//! | 16..16+H     | header: UTF-8 JSON, padded with spaces                              |
//! | …            | data blocks at the offsets the header lists (16-byte aligned)       |
//! | last 4 bytes | u32 LE CRC-32 (IEEE, as zlib) of every byte before it               |
//!
//! Writes go to a temporary file in the target directory and are renamed over the target, so
//! a crash never leaves a half-written file under the final name.

use crate::error::{Error, Result};
use serde_json::{json, Map, Value};
use std::io::Write;
use std::path::Path;

/// One data block: a name, its element type, shape and little-endian bytes.
pub struct Block<'a> {
    pub name: &'a str,
    pub dtype: &'a str,
    pub shape: Vec<usize>,
    pub bytes: Vec<u8>,
}

fn align16(n: usize) -> usize {
    n.div_ceil(16) * 16
}

/// Serialises a container to bytes. `header` must be a JSON object; a `blocks` entry with each
/// block's dtype, shape, offset and byte count is added to it.
pub fn encode(
    magic: &[u8; 8],
    version: u32,
    mut header: Map<String, Value>,
    blocks: &[Block],
) -> Vec<u8> {
    // The block offsets depend on the header's length, which depends on the offsets' digits:
    // iterate until the layout is stable (two passes in practice).
    let mut header_len = 0usize;
    let mut text;
    loop {
        let mut offset = align16(16 + header_len);
        let mut entries = Map::new();
        for b in blocks {
            entries.insert(
                b.name.to_string(),
                json!({"dtype": b.dtype, "shape": b.shape, "offset": offset, "bytes": b.bytes.len()}),
            );
            offset = align16(offset + b.bytes.len());
        }
        header.insert("blocks".into(), Value::Object(entries));
        text = serde_json::to_string(&Value::Object(header.clone())).expect("JSON header");
        let padded = align16(16 + text.len()) - 16;
        if padded == header_len {
            break;
        }
        header_len = padded;
    }
    while text.len() < header_len {
        text.push(' ');
    }
    let mut out = Vec::with_capacity(
        header_len + 16 + blocks.iter().map(|b| b.bytes.len() + 16).sum::<usize>(),
    );
    out.extend_from_slice(magic);
    out.extend_from_slice(&version.to_le_bytes());
    out.extend_from_slice(&(header_len as u32).to_le_bytes());
    out.extend_from_slice(text.as_bytes());
    for b in blocks {
        out.resize(align16(out.len()), 0);
        out.extend_from_slice(&b.bytes);
    }
    let crc = crc32fast::hash(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    out
}

/// Writes bytes to `path` atomically (temporary file in the same directory, then rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_else(|| "out".into());
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::io(path, e));
    }
    Ok(())
}

/// A parsed container: the header and the verified bytes.
pub struct Container {
    pub version: u32,
    pub header: Value,
    pub bytes: Vec<u8>,
    name: String,
}

impl Container {
    /// Checks magic, version, length and checksum. `name` labels errors (usually the path).
    pub fn decode(
        name: &str,
        bytes: Vec<u8>,
        magic: &[u8; 8],
        supported_version: u32,
    ) -> Result<Self> {
        let fail = |why: String| Err(Error::format(name, why));
        if bytes.len() < 20 {
            return fail(format!(
                "truncated: {} bytes is too short for a header",
                bytes.len()
            ));
        }
        if &bytes[..8] != magic {
            return fail(format!(
                "wrong magic {:?}: not a {} file",
                String::from_utf8_lossy(&bytes[..8]),
                String::from_utf8_lossy(magic)
            ));
        }
        let version = u32::from_le_bytes(bytes[8..12].try_into().unwrap());
        if version != supported_version {
            return fail(format!(
                "unknown version {version} (this build reads version {supported_version})"
            ));
        }
        let header_len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
        if 16 + header_len + 4 > bytes.len() {
            return fail(format!(
                "truncated: header of {header_len} bytes does not fit in {} bytes",
                bytes.len()
            ));
        }
        let header: Value = match std::str::from_utf8(&bytes[16..16 + header_len])
            .ok()
            .and_then(|t| serde_json::from_str(t).ok())
        {
            Some(v @ Value::Object(_)) => v,
            _ => return fail("the header is not a JSON object".into()),
        };
        let container = Container {
            version,
            header,
            bytes,
            name: name.to_string(),
        };
        // Size before checksum: a truncated file is reported as truncated, not as corrupt.
        let blocks = container
            .header
            .get("blocks")
            .and_then(Value::as_object)
            .cloned()
            .unwrap_or_default();
        let end = blocks
            .values()
            .filter_map(|b| {
                Some(b.get("offset")?.as_u64()? as usize + b.get("bytes")?.as_u64()? as usize)
            })
            .max()
            .unwrap_or(16 + header_len);
        let body = container.bytes.len() - 4;
        if end > body {
            return fail(format!(
                "truncated: the header's blocks need {} bytes, the file has {}",
                end + 4,
                container.bytes.len()
            ));
        }
        let stored = u32::from_le_bytes(container.bytes[body..].try_into().unwrap());
        let actual = crc32fast::hash(&container.bytes[..body]);
        if stored != actual {
            return fail(format!("checksum mismatch (stored {stored:08x}, computed {actual:08x}): the file is corrupt"));
        }
        Ok(container)
    }

    pub fn read(path: &Path, magic: &[u8; 8], supported_version: u32) -> Result<Self> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        Self::decode(&path.display().to_string(), bytes, magic, supported_version)
    }

    pub fn error(&self, why: impl Into<String>) -> Error {
        Error::format(&self.name, why)
    }

    /// A header field, or an error naming it.
    pub fn field(&self, key: &str) -> Result<&Value> {
        self.header
            .get(key)
            .ok_or_else(|| self.error(format!("header lacks '{key}'")))
    }

    /// The bytes of a block after checking its dtype and shape.
    pub fn block(&self, name: &str, dtype: &str, shape: &[usize]) -> Result<&[u8]> {
        let b = self
            .header
            .get("blocks")
            .and_then(|b| b.get(name))
            .ok_or_else(|| self.error(format!("missing block '{name}'")))?;
        let got_dtype = b.get("dtype").and_then(Value::as_str).unwrap_or("");
        if got_dtype != dtype {
            return Err(self.error(format!(
                "block '{name}' has dtype '{got_dtype}', expected '{dtype}'"
            )));
        }
        let got_shape: Vec<usize> = b
            .get("shape")
            .and_then(Value::as_array)
            .map(|a| {
                a.iter()
                    .filter_map(|x| x.as_u64().map(|v| v as usize))
                    .collect()
            })
            .unwrap_or_default();
        if got_shape != shape {
            return Err(self.error(format!(
                "block '{name}' has shape {got_shape:?}, the header's axes need {shape:?}"
            )));
        }
        let elem = match dtype {
            "u8" => 1,
            "f16" => 2,
            _ => 4,
        };
        let count: usize = shape.iter().product();
        let offset = b.get("offset").and_then(Value::as_u64).unwrap_or(u64::MAX) as usize;
        let len = b.get("bytes").and_then(Value::as_u64).unwrap_or(0) as usize;
        if len != count * elem {
            return Err(self.error(format!(
                "block '{name}' holds {len} bytes, its shape needs {}",
                count * elem
            )));
        }
        self.bytes
            .get(offset..offset.saturating_add(len))
            .ok_or_else(|| self.error(format!("block '{name}' lies outside the file")))
    }

    pub fn f32_block(&self, name: &str, shape: &[usize]) -> Result<Vec<f32>> {
        let bytes = self.block(name, "f32", shape)?;
        let v: Vec<f32> = bytes
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
            .collect();
        if v.iter().any(|x| !x.is_finite()) {
            return Err(self.error(format!("block '{name}' holds non-finite values")));
        }
        Ok(v)
    }

    pub fn f16_block(&self, name: &str, shape: &[usize]) -> Result<Vec<f32>> {
        let bytes = self.block(name, "f16", shape)?;
        let v: Vec<f32> = bytes
            .chunks_exact(2)
            .map(|c| half::f16::from_le_bytes([c[0], c[1]]).to_f32())
            .collect();
        if v.iter().any(|x| !x.is_finite()) {
            return Err(self.error(format!("block '{name}' holds non-finite values")));
        }
        Ok(v)
    }
}

pub fn f32_bytes(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

pub fn f16_bytes(values: &[f32]) -> Vec<u8> {
    values
        .iter()
        .flat_map(|v| half::f16::from_f32(*v).to_le_bytes())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Vec<u8> {
        let mut h = Map::new();
        h.insert("hello".into(), json!("world"));
        encode(
            b"TESTFILE",
            3,
            h,
            &[Block {
                name: "x",
                dtype: "f32",
                shape: vec![2, 3],
                bytes: f32_bytes(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]),
            }],
        )
    }

    #[test]
    fn round_trip_and_alignment() {
        let bytes = sample();
        let c = Container::decode("t", bytes, b"TESTFILE", 3).unwrap();
        assert_eq!(
            c.f32_block("x", &[2, 3]).unwrap(),
            vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
        );
        let offset = c.header["blocks"]["x"]["offset"].as_u64().unwrap();
        assert_eq!(offset % 16, 0);
        assert!(c
            .f32_block("x", &[3, 2])
            .unwrap_err()
            .to_string()
            .contains("shape"));
    }

    #[test]
    fn rejects_damage_with_a_reason() {
        let good = sample();
        let check = |bytes: Vec<u8>, needle: &str| {
            let e = Container::decode("t", bytes, b"TESTFILE", 3)
                .err()
                .expect("must fail")
                .to_string();
            assert!(e.contains(needle), "{e} should mention {needle}");
        };
        let mut b = good.clone();
        b[0] = b'X';
        check(b, "magic");
        let mut b = good.clone();
        b[8] = 9;
        check(b, "version");
        check(good[..good.len() - 10].to_vec(), "truncated");
        check(good[..10].to_vec(), "truncated");
        let mut b = good.clone();
        let n = b.len();
        b[n - 8] ^= 0x40;
        check(b, "checksum");
    }
}
