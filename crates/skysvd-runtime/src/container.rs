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
//! Writes go to a uniquely named temporary file in the target directory and are renamed over
//! the target, so a crash never leaves a half-written file under the final name; only regular
//! files are replaced (docs/reliability.md).

use crate::error::{Error, Result};
use rayon::prelude::*;
use serde_json::{json, Map, Value};
use std::borrow::Cow;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;

/// One data block: a name, its element type, shape and little-endian bytes, and how the file
/// stores them (`coding`: `None` as they are).
pub struct Block<'a> {
    pub name: String,
    pub dtype: &'a str,
    pub shape: Vec<usize>,
    pub bytes: Vec<u8>,
    pub coding: Option<Deflate>,
}

impl Block<'_> {
    /// A coded block's chunks as the file stores them.
    fn chunks(&self, d: &Deflate) -> Vec<Vec<u8>> {
        d.encode(&self.bytes, &self.shape, element_bytes(self.dtype))
    }

    /// Each chunk's stored bytes (one chunk of the whole block when it is stored as it is).
    pub fn stored_sizes(&self) -> Vec<usize> {
        match &self.coding {
            None => vec![self.bytes.len()],
            Some(d) => self.chunks(d).iter().map(Vec::len).collect(),
        }
    }

    /// The bytes the file stores for this block (borrowed when stored as they are: a table's
    /// blocks are hundreds of MB) and its `codec` entry.
    fn stored(&self) -> (Cow<'_, [u8]>, Option<Value>) {
        match &self.coding {
            None => (Cow::Borrowed(&self.bytes), None),
            Some(d) => {
                let chunks = self.chunks(d);
                let sizes: Vec<usize> = chunks.iter().map(Vec::len).collect();
                (Cow::Owned(chunks.concat()), Some(d.header(&sizes)))
            }
        }
    }
}

/// Bytes per element of a block's dtype.
fn element_bytes(dtype: &str) -> usize {
    match dtype {
        "u8" => 1,
        "f16" => 2,
        "f64" => 8,
        _ => 4,
    }
}

/// A block stored deflated (docs/formats.md "Coded blocks"). The block is split along
/// `chunk_axis` into sub-arrays (index i on that axis, the other axes row-major; no chunk
/// axis: the whole block is one chunk), each deflated on its own (RFC 1951, raw), so that a
/// chunk's stored size is its own — a model's bytes are then a sum over its terms. Before
/// deflating, each chunk replaces every element by its difference (as an unsigned
/// little-endian integer of the element's size, wrapping) from the element before it along
/// each of `delta_axes` in turn, and then stores its elements' bytes as planes (every
/// element's byte 0, then every byte 1, …): smooth data becomes small numbers whose high
/// bytes are nearly constant, which deflate codes in a few bits (measured in docs/error.md).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Deflate {
    pub chunk_axis: Option<usize>,
    pub delta_axes: Vec<usize>,
}

/// Deflate level of the writer: 10 (miniz's highest) saved 0.01 % of the default model for 5 %
/// more compress time, 6 cost 0.9 %; the format does not depend on it.
const DEFLATE_LEVEL: u8 = 9;

/// A reader inflates at most this many bytes per stored byte of a file, or 16 MiB if more
/// (deflate itself allows ~1000: a small hostile file must not claim gigabytes).
pub const MAX_INFLATE_RATIO: u64 = 64;
const MIN_INFLATE_ALLOWANCE: u64 = 16 << 20;

/// Where chunk i of an array lies: `outer` runs of `inner` bytes, run o at
/// (o · count + i) · inner, `count` = the chunk axis's length (1: the whole array).
struct ChunkLayout {
    outer: usize,
    count: usize,
    inner: usize,
}

impl ChunkLayout {
    fn new(shape: &[usize], elem: usize, axis: Option<usize>) -> Self {
        match axis {
            None => ChunkLayout {
                outer: 1,
                count: 1,
                inner: shape.iter().product::<usize>() * elem,
            },
            Some(axis) => ChunkLayout {
                outer: shape[..axis].iter().product(),
                count: shape[axis],
                inner: shape[axis + 1..].iter().product::<usize>() * elem,
            },
        }
    }

    fn chunk_bytes(&self) -> usize {
        self.outer * self.inner
    }

    fn gather(&self, bytes: &[u8], i: usize) -> Vec<u8> {
        (0..self.outer)
            .flat_map(|o| {
                let start = (o * self.count + i) * self.inner;
                bytes[start..start + self.inner].iter().copied()
            })
            .collect()
    }

    fn scatter(&self, chunk: &[u8], i: usize, out: &mut [u8]) {
        for (o, run) in chunk.chunks_exact(self.inner.max(1)).enumerate() {
            let start = (o * self.count + i) * self.inner;
            out[start..start + self.inner].copy_from_slice(run);
        }
    }
}

/// An element of 1, 2, 4 or 8 bytes as an unsigned little-endian integer.
fn element(bytes: &[u8], x: usize, elem: usize) -> u64 {
    let mut v = [0u8; 8];
    v[..elem].copy_from_slice(&bytes[x * elem..(x + 1) * elem]);
    u64::from_le_bytes(v)
}

fn set_element(bytes: &mut [u8], x: usize, elem: usize, v: u64) {
    bytes[x * elem..(x + 1) * elem].copy_from_slice(&v.to_le_bytes()[..elem]);
}

impl Deflate {
    /// (stride, length) in elements of each delta axis within a chunk, whose axes are the
    /// array's without the chunk axis.
    fn delta_steps(&self, shape: &[usize]) -> Vec<(usize, usize)> {
        self.delta_axes
            .iter()
            .map(|&axis| {
                let stride = (axis + 1..shape.len())
                    .filter(|&j| Some(j) != self.chunk_axis)
                    .map(|j| shape[j])
                    .product();
                (stride, shape[axis])
            })
            .collect()
    }

    /// Each chunk's stored bytes, in chunk order.
    pub fn encode(&self, bytes: &[u8], shape: &[usize], elem: usize) -> Vec<Vec<u8>> {
        let layout = ChunkLayout::new(shape, elem, self.chunk_axis);
        let steps = self.delta_steps(shape);
        let mask = u64::MAX >> (64 - 8 * elem);
        (0..layout.count)
            .into_par_iter()
            .map(|i| {
                let mut chunk = layout.gather(bytes, i);
                let n = chunk.len() / elem;
                for &(stride, len) in &steps {
                    // Back to front, so each difference reads the value before it.
                    for x in (0..n).rev() {
                        if (x / stride) % len > 0 {
                            let d = element(&chunk, x, elem).wrapping_sub(element(
                                &chunk,
                                x - stride,
                                elem,
                            ));
                            set_element(&mut chunk, x, elem, d & mask);
                        }
                    }
                }
                let planes: Vec<u8> = (0..elem)
                    .flat_map(|b| chunk.iter().skip(b).step_by(elem).copied())
                    .collect();
                miniz_oxide::deflate::compress_to_vec(&planes, DEFLATE_LEVEL)
            })
            .collect()
    }

    /// The header entry's `codec` object for chunks of `sizes` stored bytes.
    fn header(&self, sizes: &[usize]) -> Value {
        let mut codec = json!({"name": "deflate", "delta_axes": self.delta_axes, "chunks": sizes});
        if let Some(a) = self.chunk_axis {
            codec["chunk_axis"] = json!(a);
        }
        codec
    }

    /// Reads a header's `codec` object for a block of `shape` stored in `len` bytes: the
    /// coding and each chunk's stored size, or what is wrong.
    fn from_header(
        codec: &Value,
        shape: &[usize],
        len: usize,
    ) -> std::result::Result<(Deflate, Vec<usize>), String> {
        let name = codec.get("name").and_then(Value::as_str).unwrap_or("");
        if name != "deflate" {
            return Err(format!("codec '{name}' is not 'deflate'"));
        }
        let axis = |v: &Value, key: &str| match v.as_u64() {
            Some(a) if (a as usize) < shape.len() => Ok(a as usize),
            _ => Err(format!(
                "codec.{key} {v} is not an axis of its shape {shape:?}"
            )),
        };
        let chunk_axis = match codec.get("chunk_axis") {
            None => None,
            Some(v) => Some(axis(v, "chunk_axis")?),
        };
        let deltas = codec
            .get("delta_axes")
            .and_then(Value::as_array)
            .ok_or("codec lacks a list 'delta_axes'")?;
        let mut delta_axes = Vec::with_capacity(deltas.len());
        for v in deltas {
            let a = axis(v, "delta_axes")?;
            if Some(a) == chunk_axis || delta_axes.contains(&a) {
                return Err(format!(
                    "codec.delta_axes {deltas:?} repeat an axis or name the chunk axis"
                ));
            }
            delta_axes.push(a);
        }
        let count = chunk_axis.map_or(1, |a| shape[a]);
        let sizes: Vec<usize> = codec
            .get("chunks")
            .and_then(Value::as_array)
            .map(|a| {
                a.iter()
                    .filter_map(|v| v.as_u64().map(|n| n as usize))
                    .collect()
            })
            .unwrap_or_default();
        if sizes.len() != count {
            return Err(format!(
                "codec.chunks lists {} chunks, its shape {shape:?} needs {count}",
                sizes.len()
            ));
        }
        let total = sizes.iter().try_fold(0usize, |a, &n| a.checked_add(n));
        if total != Some(len) {
            return Err(format!(
                "codec.chunks do not add up to its {len} stored bytes"
            ));
        }
        Ok((
            Deflate {
                chunk_axis,
                delta_axes,
            },
            sizes,
        ))
    }

    /// Inflates `stored` (chunks of `sizes` bytes) into the block's `needed` bytes.
    fn decode(
        &self,
        stored: &[u8],
        sizes: &[usize],
        shape: &[usize],
        elem: usize,
        needed: usize,
    ) -> std::result::Result<Vec<u8>, String> {
        let layout = ChunkLayout::new(shape, elem, self.chunk_axis);
        let steps = self.delta_steps(shape);
        let mask = u64::MAX >> (64 - 8 * elem);
        let mut out = vec![0u8; needed];
        let mut planes = vec![0u8; layout.chunk_bytes()];
        let mut chunk = vec![0u8; layout.chunk_bytes()];
        let n = chunk.len() / elem;
        let mut start = 0;
        for (i, &size) in sizes.iter().enumerate() {
            let input = &stored[start..start + size];
            start += size;
            let written = miniz_oxide::inflate::decompress_slice_iter_to_slice(
                &mut planes,
                std::iter::once(input),
                false,
                true,
            );
            match written {
                Ok(w) if w == planes.len() => {}
                Ok(w) => {
                    return Err(format!(
                        "chunk {i} inflates to {w} bytes, its shape needs {}",
                        planes.len()
                    ))
                }
                Err(miniz_oxide::inflate::TINFLStatus::HasMoreOutput) => {
                    return Err(format!(
                        "chunk {i} inflates to more than the {} bytes its shape needs",
                        planes.len()
                    ))
                }
                Err(_) => return Err(format!("chunk {i} is not a valid deflate stream")),
            }
            for (b, plane) in planes.chunks_exact(n.max(1)).enumerate() {
                for (x, v) in plane.iter().enumerate() {
                    chunk[x * elem + b] = *v;
                }
            }
            for &(stride, len) in steps.iter().rev() {
                for x in 0..n {
                    if (x / stride) % len > 0 {
                        let v = element(&chunk, x, elem).wrapping_add(element(
                            &chunk,
                            x - stride,
                            elem,
                        ));
                        set_element(&mut chunk, x, elem, v & mask);
                    }
                }
            }
            layout.scatter(&chunk, i, &mut out);
        }
        Ok(out)
    }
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
    let stored: Vec<(Cow<[u8]>, Option<Value>)> = blocks.iter().map(Block::stored).collect();
    let mut header_len = 0usize;
    let mut text;
    loop {
        let mut offset = align16(16 + header_len);
        let mut entries = Map::new();
        for (b, (bytes, codec)) in blocks.iter().zip(&stored) {
            let mut entry =
                json!({"dtype": b.dtype, "shape": b.shape, "offset": offset, "bytes": bytes.len()});
            if let Some(codec) = codec {
                entry["codec"] = codec.clone();
            }
            entries.insert(b.name.to_string(), entry);
            offset = align16(offset + bytes.len());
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
    let mut out =
        Vec::with_capacity(header_len + 16 + stored.iter().map(|b| b.0.len() + 16).sum::<usize>());
    out.extend_from_slice(magic);
    out.extend_from_slice(&version.to_le_bytes());
    out.extend_from_slice(&(header_len as u32).to_le_bytes());
    out.extend_from_slice(text.as_bytes());
    for (bytes, _) in &stored {
        out.resize(align16(out.len()), 0);
        out.extend_from_slice(bytes);
    }
    let crc = crc32fast::hash(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    out
}

/// Temporary files being written now: removed by [`remove_temporaries`] when the process is
/// interrupted (the CLI calls it on SIGINT/SIGTERM), so a killed write leaves nothing behind.
static TEMPORARIES: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());

/// Removes every temporary file of a write still in progress (safe to call at any time, from
/// any thread; a later rename of a removed file fails with an error instead of writing).
pub fn remove_temporaries() {
    let list = TEMPORARIES.lock().unwrap_or_else(|e| e.into_inner());
    for p in list.iter() {
        let _ = std::fs::remove_file(p);
    }
}

fn register(path: &Path) {
    TEMPORARIES
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .push(path.to_path_buf());
}

fn unregister(path: &Path) {
    let mut list = TEMPORARIES.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(i) = list.iter().position(|p| p == path) {
        list.swap_remove(i);
    }
}

/// The file an output path designates: the path itself when it is missing or a regular file,
/// the final target of a symbolic link to a regular file (written through: the link stays, the
/// file it names is replaced), and an error for anything else — a directory, FIFO, socket or
/// device node is never replaced, nor a dangling link.
pub fn output_target(path: &Path) -> std::io::Result<PathBuf> {
    use std::io::{Error as IoError, ErrorKind};
    let refuse = |what: &str| {
        IoError::new(
            ErrorKind::InvalidInput,
            format!("is {what}; outputs replace only regular files (or create missing ones)"),
        )
    };
    let meta = match std::fs::symlink_metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == ErrorKind::NotFound => return Ok(path.to_path_buf()),
        Err(e) => return Err(e),
    };
    let (target, meta) = if meta.file_type().is_symlink() {
        let target = std::fs::canonicalize(path)
            .map_err(|_| refuse("a symbolic link to nothing (a dangling link)"))?;
        let meta = std::fs::metadata(&target)?;
        (target, meta)
    } else {
        (path.to_path_buf(), meta)
    };
    let kind = meta.file_type();
    if kind.is_file() {
        return Ok(target);
    }
    Err(refuse(if kind.is_dir() {
        "a directory"
    } else {
        special_kind(&kind)
    }))
}

#[cfg(unix)]
fn special_kind(kind: &std::fs::FileType) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    if kind.is_fifo() {
        "a FIFO (named pipe)"
    } else if kind.is_socket() {
        "a socket"
    } else if kind.is_char_device() || kind.is_block_device() {
        "a device node"
    } else {
        "not a regular file"
    }
}

#[cfg(not(unix))]
fn special_kind(_: &std::fs::FileType) -> &'static str {
    "not a regular file"
}

/// Writes bytes to `path` atomically: a new temporary file with a unique name beside the
/// target (created exclusively, so it never clobbers anything), synced, then renamed over the
/// target. Only a missing path or a regular file is replaced; a symbolic link is written
/// through to the regular file it names ([`output_target`]). An existing file keeps its
/// permissions. The temporary is removed on failure and on SIGINT/SIGTERM.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let target = output_target(path).map_err(|e| Error::io(path, e))?;
    let dir = target
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_else(|| "out".into());
    let (tmp, mut file) = create_temporary(dir, &name).map_err(|e| Error::io(path, e))?;
    let result = (|| {
        if let Ok(meta) = std::fs::metadata(&target) {
            file.set_permissions(meta.permissions())?;
        }
        file.write_all(bytes)?;
        file.sync_all()?;
        drop(file);
        pause_for_tests();
        std::fs::rename(&tmp, &target)
    })();
    unregister(&tmp);
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::io(path, e));
    }
    Ok(())
}

/// `SKYSVD_TEST_WRITE_PAUSE_MS`: hold every finished temporary this long before the rename, so
/// a test can interrupt a write in progress (docs/reliability.md). Unset: no pause.
fn pause_for_tests() {
    if let Some(ms) = std::env::var("SKYSVD_TEST_WRITE_PAUSE_MS")
        .ok()
        .and_then(|v| v.parse::<u64>().ok())
    {
        std::thread::sleep(std::time::Duration::from_millis(ms.min(60_000)));
    }
}

/// A new file `.NAME.PID-N-R.tmp` in `dir`, registered for removal on interruption.
fn create_temporary(dir: &Path, name: &str) -> std::io::Result<(PathBuf, std::fs::File)> {
    static COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let mut last = None;
    for _ in 0..64 {
        let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        // Clock bits make names from a reused PID differ too.
        let r = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.subsec_nanos())
            .unwrap_or(0);
        let tmp = dir.join(format!(".{name}.{}-{n}-{r:08x}.tmp", std::process::id()));
        // Registered before it exists, so no interruption can leave it behind.
        register(&tmp);
        match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
        {
            Ok(f) => return Ok((tmp, f)),
            Err(e) => {
                unregister(&tmp);
                if e.kind() != std::io::ErrorKind::AlreadyExists {
                    return Err(e);
                }
                last = Some(e);
            }
        }
    }
    Err(last.unwrap_or_else(|| std::io::Error::other("no free temporary name")))
}

/// Every block's (name, start, end) from a header, sorted by start; an error for a block
/// without a numeric offset and byte count, or whose end overflows.
fn block_extents(header: &Value) -> std::result::Result<Vec<(String, u64, u64)>, String> {
    let Some(blocks) = header.get("blocks") else {
        return Ok(vec![]);
    };
    let blocks = blocks
        .as_object()
        .ok_or_else(|| "the header's 'blocks' is not an object".to_string())?;
    let mut extents = Vec::with_capacity(blocks.len());
    for (name, b) in blocks {
        let number = |key: &str| {
            b.get(key)
                .and_then(Value::as_u64)
                .ok_or_else(|| format!("block '{name}' lacks a byte count '{key}'"))
        };
        let (offset, len) = (number("offset")?, number("bytes")?);
        let end = offset
            .checked_add(len)
            .ok_or_else(|| format!("block '{name}' ends beyond any file"))?;
        extents.push((name.clone(), offset, end));
    }
    extents.sort_by_key(|e| (e.1, e.2));
    Ok(extents)
}

/// A parsed container: the header and the verified bytes.
pub struct Container {
    pub version: u32,
    pub header: Value,
    pub bytes: Vec<u8>,
    name: String,
    /// Bytes inflated from coded blocks so far, held under [`MAX_INFLATE_RATIO`].
    inflated: std::sync::atomic::AtomicU64,
}

impl Container {
    /// Checks magic, version (1 ..= `newest_version`), length and checksum. `name` labels
    /// errors (usually the path).
    pub fn decode(
        name: &str,
        bytes: Vec<u8>,
        magic: &[u8; 8],
        newest_version: u32,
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
        if !(1..=newest_version).contains(&version) {
            let known = match newest_version {
                1 => "version 1".to_string(),
                n => format!("versions 1 to {n}"),
            };
            return fail(format!(
                "unknown version {version} (this build reads {known})"
            ));
        }
        let header_len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
        if header_len % 16 != 0 {
            return fail(format!(
                "header length {header_len} is not a multiple of 16 (the format pads it)"
            ));
        }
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
            inflated: 0.into(),
        };
        // Size before checksum: a truncated file is reported as truncated, not as corrupt.
        let extents = match block_extents(&container.header) {
            Ok(e) => e,
            Err(why) => return fail(why),
        };
        let body = container.bytes.len() - 4;
        let end = extents
            .iter()
            .map(|e| e.2)
            .max()
            .unwrap_or(16 + header_len as u64);
        if end > body as u64 {
            return fail(format!(
                "truncated: the header's blocks need {} bytes, the file has {}",
                end.saturating_add(4),
                container.bytes.len()
            ));
        }
        // Where the writer puts blocks: after the header, 16-byte aligned, disjoint.
        let mut previous: Option<&(String, u64, u64)> = None;
        for e in &extents {
            let (name, start, _) = e;
            if *start < 16 + header_len as u64 || start % 16 != 0 {
                return fail(format!(
                    "block '{name}' starts at byte {start}, not on a 16-byte boundary after the header (which ends at {})",
                    16 + header_len
                ));
            }
            if let Some((other, _, other_end)) = previous {
                if start < other_end {
                    return fail(format!("block '{name}' overlaps block '{other}'"));
                }
            }
            previous = Some(e);
        }
        let stored = u32::from_le_bytes(container.bytes[body..].try_into().unwrap());
        let actual = crc32fast::hash(&container.bytes[..body]);
        if stored != actual {
            return fail(format!("checksum mismatch (stored {stored:08x}, computed {actual:08x}): the file is corrupt"));
        }
        Ok(container)
    }

    pub fn read(path: &Path, magic: &[u8; 8], newest_version: u32) -> Result<Self> {
        let bytes = read_file(path, PARALLEL_BYTES).map_err(|e| Error::io(path, e))?;
        Self::decode(&path.display().to_string(), bytes, magic, newest_version)
    }

    /// The name errors carry (usually the path).
    pub fn name(&self) -> &str {
        &self.name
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

    /// The bytes of a block after checking its dtype and shape (inflated if coded).
    pub fn block(&self, name: &str, dtype: &str, shape: &[usize]) -> Result<Cow<'_, [u8]>> {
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
        let elem = element_bytes(dtype);
        let needed = shape
            .iter()
            .try_fold(elem, |n: usize, d| n.checked_mul(*d))
            .ok_or_else(|| self.error(format!("block '{name}': shape {shape:?} is too large")))?;
        let offset = b.get("offset").and_then(Value::as_u64).unwrap_or(u64::MAX) as usize;
        let len = b.get("bytes").and_then(Value::as_u64).unwrap_or(0) as usize;
        let Some(codec) = b.get("codec") else {
            if len != needed {
                return Err(self.error(format!(
                    "block '{name}' holds {len} bytes, its shape needs {needed}"
                )));
            }
            return self
                .bytes
                .get(offset..offset.saturating_add(len))
                .map(Cow::Borrowed)
                .ok_or_else(|| self.error(format!("block '{name}' lies outside the file")));
        };
        let fail = |why: String| self.error(format!("block '{name}': {why}"));
        let (coding, sizes) = Deflate::from_header(codec, shape, len).map_err(fail)?;
        let stored = self
            .bytes
            .get(offset..offset.saturating_add(len))
            .ok_or_else(|| self.error(format!("block '{name}' lies outside the file")))?;
        let allowance = (self.bytes.len() as u64 * MAX_INFLATE_RATIO).max(MIN_INFLATE_ALLOWANCE);
        let total = self.inflated.fetch_add(needed as u64, Ordering::Relaxed) + needed as u64;
        if total > allowance {
            return Err(fail(format!(
                "the coded blocks inflate to more than {MAX_INFLATE_RATIO}x the file's {} bytes",
                self.bytes.len()
            )));
        }
        coding
            .decode(stored, &sizes, shape, elem, needed)
            .map(Cow::Owned)
            .map_err(fail)
    }

    pub fn f32_block(&self, name: &str, shape: &[usize]) -> Result<Vec<f32>> {
        self.finite_block(name, "f32", shape, f32::from_le_bytes, |x| x.is_finite())
    }

    pub fn f64_block(&self, name: &str, shape: &[usize]) -> Result<Vec<f64>> {
        self.finite_block(name, "f64", shape, f64::from_le_bytes, |x| x.is_finite())
    }

    pub fn f16_block(&self, name: &str, shape: &[usize]) -> Result<Vec<f32>> {
        let decode = |b: [u8; 2]| half::f16::from_le_bytes(b).to_f32();
        self.finite_block(name, "f16", shape, decode, |x| x.is_finite())
    }

    /// A block's values of `N` bytes each, decoded; refused unless every one is `finite`.
    fn finite_block<T: Clone + Default + Send, const N: usize>(
        &self,
        name: &str,
        dtype: &str,
        shape: &[usize],
        decode: impl Fn([u8; N]) -> T + Sync,
        finite: impl Fn(&T) -> bool,
    ) -> Result<Vec<T>> {
        let v = decode_values(&self.block(name, dtype, shape)?, decode, PARALLEL_BYTES);
        if first_failing(&v, finite).is_some() {
            return Err(self.error(format!("block '{name}' holds non-finite values")));
        }
        Ok(v)
    }
}

/// Sizes past which a file is read, and a block decoded, on several threads: a table's
/// hundreds of megabytes cost more in the fresh pages they fill (zeroed by the kernel as they
/// are first touched) than in the copying, and the pages are then touched in parallel.
const PARALLEL_BYTES: usize = 64 << 20;

/// The whole of a file (as `std::fs::read`), one of `parallel_bytes` or more read in parallel
/// parts.
fn read_file(path: &Path, parallel_bytes: usize) -> std::io::Result<Vec<u8>> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileExt;
        let file = std::fs::File::open(path)?;
        let len = usize::try_from(file.metadata()?.len()).unwrap_or(usize::MAX);
        if len >= parallel_bytes.max(1) {
            let mut bytes = zeroed_bytes(len)?;
            let part = len.div_ceil(rayon::current_num_threads().max(1));
            bytes
                .par_chunks_mut(part)
                .enumerate()
                .try_for_each(|(k, chunk)| file.read_exact_at(chunk, (k * part) as u64))?;
            // (A file that grew while it was read is read again whole, as fs::read would end.)
            if file.metadata()?.len() == len as u64 {
                return Ok(bytes);
            }
        }
    }
    std::fs::read(path)
}

/// `len` zero bytes from the allocator (pages not yet touched), or an out-of-memory error where
/// they cannot be had (as `fs::read` reports it for a huge or sparse file), not an abort.
fn zeroed_bytes(len: usize) -> std::io::Result<Vec<u8>> {
    let out_of_memory = || std::io::Error::from(std::io::ErrorKind::OutOfMemory);
    if len == 0 {
        return Ok(Vec::new());
    }
    let layout = std::alloc::Layout::array::<u8>(len).map_err(|_| out_of_memory())?;
    // SAFETY: the layout's size is not zero.
    let ptr = unsafe { std::alloc::alloc_zeroed(layout) };
    if ptr.is_null() {
        return Err(out_of_memory());
    }
    // SAFETY: `ptr` comes from the global allocator with the layout of `len` bytes (a
    // `Vec<u8>`'s of capacity `len`), and all `len` bytes are initialised (zero).
    Ok(unsafe { Vec::from_raw_parts(ptr, len, len) })
}

/// Values of `N` bytes each, decoded (a block of `parallel_bytes` or more in parallel).
fn decode_values<T: Clone + Default + Send, const N: usize>(
    bytes: &[u8],
    decode: impl Fn([u8; N]) -> T + Sync,
    parallel_bytes: usize,
) -> Vec<T> {
    let one = |c: &[u8]| decode(c.try_into().expect("chunks of N bytes"));
    if bytes.len() < parallel_bytes {
        return bytes.chunks_exact(N).map(one).collect();
    }
    // (Zeroed by the allocator: the pages are first touched by the parallel decoding.)
    let mut values = vec![T::default(); bytes.len() / N];
    const PART: usize = 1 << 16;
    values
        .par_chunks_mut(PART)
        .zip(bytes.par_chunks(PART * N))
        .for_each(|(dst, src)| {
            dst.iter_mut()
                .zip(src.chunks_exact(N))
                .for_each(|(d, c)| *d = one(c))
        });
    values
}

/// The index of the first value failing `ok`, if any. Whole chunks are tested without
/// branching (a loop that vectorises: a table's hundreds of millions of values nearly all
/// pass), then the failing chunk is searched.
pub fn first_failing<T>(values: &[T], ok: impl Fn(&T) -> bool) -> Option<usize> {
    const CHUNK: usize = 1024;
    values.chunks(CHUNK).enumerate().find_map(|(k, chunk)| {
        if chunk.iter().fold(true, |all, v| all & ok(v)) {
            None
        } else {
            chunk.iter().position(|v| !ok(v)).map(|i| k * CHUNK + i)
        }
    })
}

pub fn f32_bytes(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

pub fn f64_bytes(values: &[f64]) -> Vec<u8> {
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

    #[test]
    fn first_failing_finds_the_first_bad_value_in_any_chunk() {
        let ok = |v: &f32| v.is_finite();
        let mut values = vec![1.0f32; 5000];
        assert_eq!(super::first_failing(&values, ok), None);
        assert_eq!(super::first_failing(&values[..0], ok), None);
        for bad in [0, 1023, 1024, 2047, 4999] {
            values[bad] = f32::NAN;
            values[4999] = f32::INFINITY;
            assert_eq!(super::first_failing(&values, ok), Some(bad), "{bad}");
            values[bad] = 1.0;
            values[4999] = 1.0;
        }
    }

    #[test]
    fn large_files_and_blocks_read_in_parallel_as_in_one_pass() {
        let values: Vec<f32> = (0..300_001).map(|i| (i as f32 * 0.37).sin()).collect();
        let bytes = f32_bytes(&values);
        for parallel in [0, 1000, usize::MAX] {
            let got = super::decode_values(&bytes, f32::from_le_bytes, parallel);
            assert_eq!(got, values, "parallel from {parallel} bytes");
        }
        let dir = std::env::temp_dir().join(format!("skysvd-read-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("big.bin");
        std::fs::write(&path, &bytes).unwrap();
        for parallel in [0, 4096, usize::MAX] {
            assert_eq!(super::read_file(&path, parallel).unwrap(), bytes);
        }
        std::fs::write(&path, b"").unwrap();
        assert!(super::read_file(&path, 0).unwrap().is_empty());
        // A length no allocator can give is an error, not an abort.
        for huge in [usize::MAX, isize::MAX as usize] {
            let e = super::zeroed_bytes(huge).unwrap_err();
            assert_eq!(e.kind(), std::io::ErrorKind::OutOfMemory);
        }
        assert!(super::zeroed_bytes(0).unwrap().is_empty());
        assert_eq!(super::zeroed_bytes(5).unwrap(), vec![0u8; 5]);
        let missing = super::read_file(&dir.join("missing"), 0).unwrap_err();
        assert_eq!(missing.kind(), std::io::ErrorKind::NotFound);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    fn sample() -> Vec<u8> {
        let mut h = Map::new();
        h.insert("hello".into(), json!("world"));
        encode(
            b"TESTFILE",
            3,
            h,
            &[Block {
                name: "x".into(),
                dtype: "f32",
                shape: vec![2, 3],
                bytes: f32_bytes(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]),
                coding: None,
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

    /// A container of one coded block of `dtype` and `shape` holding `bytes`.
    fn coded(dtype: &'static str, shape: &[usize], bytes: Vec<u8>, coding: Deflate) -> Vec<u8> {
        encode(
            b"TESTFILE",
            3,
            Map::new(),
            &[Block {
                name: "x".into(),
                dtype,
                shape: shape.to_vec(),
                bytes,
                coding: Some(coding),
            }],
        )
    }

    /// Smooth values along every axis, with a sign change and noise in the low bits.
    fn smooth(shape: &[usize], elem: usize) -> Vec<u8> {
        let n: usize = shape.iter().product();
        (0..n * elem)
            .map(|i| {
                let x = (i / elem) as f64;
                ((x * 0.01).sin() * 120.0 + 128.0 + (i % 7) as f64) as u8
            })
            .collect()
    }

    #[test]
    fn coded_blocks_round_trip_every_layout() {
        let shape = [3, 5, 4, 6];
        for (dtype, elem) in [("u8", 1), ("f16", 2), ("f32", 4), ("f64", 8)] {
            let bytes = smooth(&shape, elem);
            for chunk_axis in [None, Some(0), Some(2), Some(3)] {
                for delta_axes in [vec![], vec![1], vec![1, 3], vec![0, 2, 1]] {
                    if delta_axes.iter().any(|&a| Some(a) == chunk_axis) {
                        continue;
                    }
                    let coding = Deflate {
                        chunk_axis,
                        delta_axes: delta_axes.clone(),
                    };
                    let file = coded(dtype, &shape, bytes.clone(), coding.clone());
                    let c = Container::decode("t", file, b"TESTFILE", 3).unwrap();
                    let got = c.block("x", dtype, &shape).unwrap();
                    assert_eq!(&got[..], &bytes[..], "{dtype} {coding:?}");
                    let entry = &c.header["blocks"]["x"];
                    let stored = entry["bytes"].as_u64().unwrap() as usize;
                    let sizes: usize = entry["codec"]["chunks"]
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(|v| v.as_u64().unwrap() as usize)
                        .sum();
                    assert_eq!(stored, sizes);
                }
            }
        }
    }

    #[test]
    fn differences_and_planes_shrink_smooth_codes() {
        let shape = [4, 64, 64];
        let bytes: Vec<u8> = (0..4 * 64 * 64)
            .map(|i| {
                let (y, x) = ((i / 64) % 64, i % 64);
                (100.0 + 60.0 * ((x as f64) * 0.1).sin() * ((y as f64) * 0.07).cos()) as u8
            })
            .collect();
        let size = |delta_axes: Vec<usize>| {
            let d = Deflate {
                chunk_axis: Some(0),
                delta_axes,
            };
            d.encode(&bytes, &shape, 1)
                .iter()
                .map(Vec::len)
                .sum::<usize>()
        };
        assert!(
            size(vec![1, 2]) < size(vec![]) * 3 / 4,
            "{} {}",
            size(vec![1, 2]),
            size(vec![])
        );
    }

    #[test]
    fn coded_blocks_refuse_damage_with_a_reason() {
        let shape = [4, 8, 8];
        let good = coded(
            "u8",
            &shape,
            smooth(&shape, 1),
            Deflate {
                chunk_axis: Some(0),
                delta_axes: vec![2],
            },
        );
        let c = Container::decode("t", good.clone(), b"TESTFILE", 3).unwrap();
        let entry = c.header["blocks"]["x"].clone();
        let (offset, len) = (
            entry["offset"].as_u64().unwrap() as usize,
            entry["bytes"].as_u64().unwrap() as usize,
        );
        // Rewrites the header's codec object (same length or shorter, padded) and the CRC.
        let with_codec = |edit: &dyn Fn(&mut Value)| {
            let mut h = c.header.clone();
            edit(&mut h["blocks"]["x"]["codec"]);
            let mut text = serde_json::to_string(&h).unwrap();
            let header_len = u32::from_le_bytes(good[12..16].try_into().unwrap()) as usize;
            assert!(
                text.len() <= header_len,
                "the edit must not grow the header"
            );
            text.extend(std::iter::repeat_n(' ', header_len - text.len()));
            let mut b = good.clone();
            b[16..16 + header_len].copy_from_slice(text.as_bytes());
            let n = b.len() - 4;
            let crc = crc32fast::hash(&b[..n]);
            b[n..].copy_from_slice(&crc.to_le_bytes());
            b
        };
        let check = |bytes: Vec<u8>, needle: &str| {
            let c = Container::decode("t", bytes, b"TESTFILE", 3).unwrap();
            let e = c
                .block("x", "u8", &shape)
                .expect_err("must fail")
                .to_string();
            assert!(e.contains(needle), "{e} should mention {needle}");
            assert!(e.contains("block 'x'"), "{e}");
        };
        check(
            with_codec(&|v| v["name"] = json!("zstd")),
            "codec 'zstd' is not 'deflate'",
        );
        check(with_codec(&|v| v["chunk_axis"] = json!(7)), "not an axis");
        check(with_codec(&|v| v["delta_axes"] = json!([0])), "chunk axis");
        check(
            with_codec(&|v| v["delta_axes"] = json!([2, 2])),
            "repeat an axis",
        );
        check(
            with_codec(&|v| {
                v.as_object_mut().unwrap().remove("delta_axes");
            }),
            "delta_axes",
        );
        check(
            with_codec(&|v| {
                let a = v["chunks"].as_array_mut().unwrap();
                a.pop();
            }),
            "lists 3 chunks",
        );
        check(
            with_codec(&|v| {
                let a = v["chunks"].as_array_mut().unwrap();
                let (x, y) = (a[0].as_u64().unwrap(), a[1].as_u64().unwrap());
                a[0] = json!(x + 1);
                a[1] = json!(y - 2);
            }),
            "do not add up",
        );
        // Chunk boundaries moved by one byte: the streams no longer end where they should.
        check(
            with_codec(&|v| {
                let a = v["chunks"].as_array_mut().unwrap();
                let (x, y) = (a[0].as_u64().unwrap(), a[1].as_u64().unwrap());
                a[0] = json!(x - 1);
                a[1] = json!(y + 1);
            }),
            "chunk 0",
        );
        // Damaged stream bytes (the CRC made to match): never a panic, a reason naming the chunk.
        for k in 0..len {
            let mut b = good.clone();
            b[offset + k] ^= 0x5a;
            let n = b.len() - 4;
            let crc = crc32fast::hash(&b[..n]);
            b[n..].copy_from_slice(&crc.to_le_bytes());
            let c = Container::decode("t", b, b"TESTFILE", 3).unwrap();
            if let Err(e) = c.block("x", "u8", &shape) {
                assert!(e.to_string().contains("chunk"), "{e}");
            }
        }
    }

    #[test]
    fn coded_blocks_cannot_claim_more_than_their_ratio() {
        // 24 MiB of zeros deflate to a few KB: over 64x the file and 16 MiB, refused.
        let shape = [3, 1024, 8192];
        let file = coded(
            "u8",
            &shape,
            vec![0; 3 * 1024 * 8192],
            Deflate {
                chunk_axis: Some(0),
                delta_axes: vec![],
            },
        );
        assert!(file.len() < 1 << 20);
        let c = Container::decode("t", file, b"TESTFILE", 3).unwrap();
        let e = c.block("x", "u8", &shape).err().unwrap().to_string();
        assert!(e.contains("more than 64x"), "{e}");
    }

    /// A fresh empty directory under the system temporary directory.
    fn scratch_dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("skysvd-container-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn entries(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn writes_create_and_replace_regular_files_only() {
        let d = scratch_dir("write");
        let out = d.join("a.bin");
        write_atomic(&out, b"one").unwrap();
        write_atomic(&out, b"two").unwrap();
        assert_eq!(std::fs::read(&out).unwrap(), b"two");
        // The old fixed temporary name of another writer is never touched.
        std::fs::write(d.join(".a.bin.tmp"), b"keep").unwrap();
        write_atomic(&out, b"three").unwrap();
        assert_eq!(std::fs::read(d.join(".a.bin.tmp")).unwrap(), b"keep");
        assert_eq!(entries(&d), vec![".a.bin.tmp", "a.bin"]);

        let sub = d.join("sub");
        std::fs::create_dir(&sub).unwrap();
        let e = write_atomic(&sub, b"x").unwrap_err().to_string();
        assert!(e.contains("is a directory"), "{e}");
        assert!(sub.is_dir());
        std::fs::remove_dir(&sub).unwrap();
        assert_eq!(entries(&d), vec![".a.bin.tmp", "a.bin"]);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn special_files_are_refused_and_links_written_through() {
        use std::os::unix::fs::{symlink, FileTypeExt, PermissionsExt};
        let d = scratch_dir("special");
        let fifo = d.join("pipe");
        let made = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .map(|s| s.success())
            .unwrap_or(false);
        if made {
            let e = write_atomic(&fifo, b"x").unwrap_err().to_string();
            assert!(e.contains("FIFO"), "{e}");
            assert!(std::fs::symlink_metadata(&fifo)
                .unwrap()
                .file_type()
                .is_fifo());
            std::fs::remove_file(&fifo).unwrap();
        }
        let null = Path::new("/dev/null");
        if null.exists() {
            let e = write_atomic(null, b"x").unwrap_err().to_string();
            assert!(e.contains("device node"), "{e}");
            assert!(std::fs::metadata(null)
                .unwrap()
                .file_type()
                .is_char_device());
        }
        // A link to a regular file: the file it names is replaced, the link stays.
        let real = d.join("real.bin");
        std::fs::write(&real, b"old").unwrap();
        std::fs::set_permissions(&real, std::fs::Permissions::from_mode(0o640)).unwrap();
        let link = d.join("link.bin");
        symlink("real.bin", &link).unwrap();
        write_atomic(&link, b"new").unwrap();
        assert!(std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());
        assert_eq!(std::fs::read(&real).unwrap(), b"new");
        assert_eq!(
            std::fs::metadata(&real).unwrap().permissions().mode() & 0o777,
            0o640
        );
        // A link to a directory or to nothing is refused.
        symlink(".", d.join("dirlink")).unwrap();
        let e = write_atomic(&d.join("dirlink"), b"x")
            .unwrap_err()
            .to_string();
        assert!(e.contains("directory"), "{e}");
        symlink("missing.bin", d.join("dangling")).unwrap();
        let e = write_atomic(&d.join("dangling"), b"x")
            .unwrap_err()
            .to_string();
        assert!(e.contains("dangling"), "{e}");
        assert!(!d.join("missing.bin").exists());
        assert_eq!(
            entries(&d),
            vec!["dangling", "dirlink", "link.bin", "real.bin"]
        );
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn interrupted_writes_leave_no_temporary() {
        let d = scratch_dir("interrupt");
        let (tmp, _file) = create_temporary(&d, "big.bin").unwrap();
        assert!(tmp.exists());
        remove_temporaries();
        assert!(!tmp.exists());
        unregister(&tmp);
        assert!(entries(&d).is_empty());
        std::fs::remove_dir_all(&d).unwrap();
    }
}
