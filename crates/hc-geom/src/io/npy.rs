//! NumPy `.npy` arrays and `.npz` archives through `ndarray-npy` (and `zip` for reading
//! archives entry by entry).
//!
//! Every file is pre-validated before `ndarray-npy` sees it: the header length, the
//! header's nesting depth (its Python-literal parser recurses) and the data length implied
//! by `shape` × item size must match the bytes present. `ndarray-npy` allocates
//! `shape`-many elements up front, so a corrupted shape would otherwise abort the process
//! on allocation instead of returning an error. Reference: NEP 1, "A simple file format
//! for NumPy arrays".

use std::io::{Cursor, Read};
use std::path::{Path, PathBuf};

use ndarray::ArrayD;
use ndarray_npy::npy::header::Header;
use ndarray_npy::{NpzWriter, ReadNpyExt, ReadableElement, WritableElement, WriteNpyExt};

use crate::error::{GeomError, Result};

/// Largest array (in bytes) an `.npz` entry may decompress to: a guard against
/// decompression bombs. FLAME's largest basis is ~50 MB.
pub const MAX_NPZ_ARRAY_BYTES: u64 = 4 << 30;

/// An array as stored, before conversion to what the caller asked for.
enum Stored {
    F32(ArrayD<f32>),
    F64(ArrayD<f64>),
    I8(ArrayD<i8>),
    I16(ArrayD<i16>),
    I32(ArrayD<i32>),
    I64(ArrayD<i64>),
    U8(ArrayD<u8>),
    U16(ArrayD<u16>),
    U32(ArrayD<u32>),
    U64(ArrayD<u64>),
    /// Fixed-width unicode strings (`<U n`: n UTF-32 code units each, NUL-padded), flat.
    Str(Vec<String>),
    /// Decoded (so invalid bytes are reported) but convertible to nothing we offer.
    Bool,
}

impl Stored {
    fn dtype(&self) -> &'static str {
        match self {
            Stored::F32(_) => "float32",
            Stored::F64(_) => "float64",
            Stored::I8(_) => "int8",
            Stored::I16(_) => "int16",
            Stored::I32(_) => "int32",
            Stored::I64(_) => "int64",
            Stored::U8(_) => "uint8",
            Stored::U16(_) => "uint16",
            Stored::U32(_) => "uint32",
            Stored::U64(_) => "uint64",
            Stored::Str(_) => "str",
            Stored::Bool => "bool",
        }
    }

    /// Float arrays widened to f64; `None` for other dtypes.
    fn into_f64(self) -> std::result::Result<ArrayD<f64>, Stored> {
        match self {
            Stored::F64(a) => Ok(a),
            Stored::F32(a) => Ok(a.mapv(f64::from)),
            other => Err(other),
        }
    }

    /// Float arrays as f32 (f64 rounded to nearest); `None` for other dtypes.
    fn into_f32(self) -> std::result::Result<ArrayD<f32>, Stored> {
        match self {
            Stored::F32(a) => Ok(a),
            Stored::F64(a) => Ok(a.mapv(|x| x as f32)),
            other => Err(other),
        }
    }

    /// Integer arrays widened to i64; error text for other dtypes or u64 values > i64::MAX.
    fn into_i64(self) -> std::result::Result<ArrayD<i64>, String> {
        Ok(match self {
            Stored::I8(a) => a.mapv(i64::from),
            Stored::I16(a) => a.mapv(i64::from),
            Stored::I32(a) => a.mapv(i64::from),
            Stored::I64(a) => a,
            Stored::U8(a) => a.mapv(i64::from),
            Stored::U16(a) => a.mapv(i64::from),
            Stored::U32(a) => a.mapv(i64::from),
            Stored::U64(a) => {
                if let Some(big) = a.iter().find(|&&x| i64::try_from(x).is_err()) {
                    return Err(format!("uint64 value {big} does not fit in int64"));
                }
                a.mapv(|x| x as i64)
            }
            other => return Err(format!("dtype {} is not an integer type", other.dtype())),
        })
    }
}

/// Where an array came from, for error messages: the file and, in an archive, the entry.
struct Origin<'a> {
    file: &'a Path,
    array: Option<&'a str>,
}

impl Origin<'_> {
    fn err(&self, reason: impl std::fmt::Display) -> GeomError {
        match self.array {
            Some(a) => GeomError::format(self.file, format!("array `{a}`: {reason}")),
            None => GeomError::format(self.file, reason.to_string()),
        }
    }
}

/// Read an `.npy` of float32 or float64 as f32 (f64 rounded to nearest), any shape.
pub fn read_npy_f32(path: impl AsRef<Path>) -> Result<ArrayD<f32>> {
    let path = path.as_ref();
    let origin = Origin {
        file: path,
        array: None,
    };
    read_stored(path)?
        .into_f32()
        .map_err(|s| origin.err(format!("dtype {} is not a float type", s.dtype())))
}

/// Read an `.npy` of float32 or float64 as f64, any shape.
pub fn read_npy_f64(path: impl AsRef<Path>) -> Result<ArrayD<f64>> {
    let path = path.as_ref();
    let origin = Origin {
        file: path,
        array: None,
    };
    read_stored(path)?
        .into_f64()
        .map_err(|s| origin.err(format!("dtype {} is not a float type", s.dtype())))
}

/// Write an array as `.npy` (little-endian, C order). Atomic.
pub fn write_npy<A: WritableElement>(path: impl AsRef<Path>, array: &ArrayD<A>) -> Result<()> {
    let path = path.as_ref();
    let mut buf = Vec::new();
    array
        .write_npy(&mut buf)
        .map_err(|e| GeomError::format(path, format!("cannot encode array as npy: {e}")))?;
    super::write_atomic(path, &buf)
}

fn read_stored(path: &Path) -> Result<Stored> {
    let bytes = std::fs::read(path).map_err(|e| GeomError::io(path, e))?;
    parse_npy(
        &bytes,
        &Origin {
            file: path,
            array: None,
        },
    )
}

/// Validate and decode one `.npy` image held in memory.
fn parse_npy(bytes: &[u8], origin: &Origin<'_>) -> Result<Stored> {
    const MAGIC: &[u8] = b"\x93NUMPY";
    if bytes.len() < 10 || &bytes[..6] != MAGIC {
        return Err(origin.err("not an .npy array (missing \\x93NUMPY magic or truncated)"));
    }
    let (len_bytes, header_len) = match bytes[6] {
        1 => (2, u16::from_le_bytes([bytes[8], bytes[9]]) as usize),
        2 | 3 if bytes.len() >= 12 => (
            4,
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
        ),
        2 | 3 => return Err(origin.err("truncated .npy header")),
        v => return Err(origin.err(format!("unsupported .npy format version {v}"))),
    };
    let data_start = 8 + len_bytes + header_len;
    if data_start > bytes.len() {
        return Err(origin.err(format!(
            "truncated .npy header: {header_len} header bytes declared, {} present",
            bytes.len() - (8 + len_bytes).min(bytes.len())
        )));
    }
    // py_literal parses nested literals recursively: bound the depth (a real header is a
    // flat dict with one tuple) so a crafted header cannot overflow the stack.
    let header_text = &bytes[8 + len_bytes..data_start];
    let mut depth = 0i32;
    for &b in header_text {
        match b {
            b'(' | b'[' | b'{' => depth += 1,
            b')' | b']' | b'}' => depth -= 1,
            _ => {}
        }
        if depth > 8 {
            return Err(origin.err(".npy header is nested too deeply"));
        }
    }
    let header = Header::from_reader(&mut &bytes[..data_start])
        .map_err(|e| origin.err(format!("bad .npy header: {e}")))?;
    let descr = header
        .type_descriptor
        .as_string()
        .ok_or_else(|| {
            origin.err(format!(
                "unsupported dtype {} (structured arrays)",
                header.type_descriptor
            ))
        })?
        .clone();
    if let Some(width) = unicode_width(&descr) {
        return decode_unicode(bytes, data_start, &header.shape, width, &descr, origin);
    }
    let item_size =
        dtype_size(&descr).ok_or_else(|| origin.err(format!("unsupported dtype `{descr}`")))?;
    let expected = header
        .shape
        .iter()
        .try_fold(item_size, |acc, &d| acc.checked_mul(d))
        .ok_or_else(|| origin.err(format!("shape {:?} overflows", header.shape)))?;
    let found = bytes.len() - data_start;
    if found != expected {
        let what = if found < expected {
            "truncated"
        } else {
            "trailing bytes"
        };
        return Err(origin.err(format!(
            "{what}: shape {:?} of `{descr}` needs {expected} data bytes, file has {found}",
            header.shape
        )));
    }
    let code = descr.get(1..).unwrap_or("");
    Ok(match code {
        "f4" => Stored::F32(decode(bytes, origin)?),
        "f8" => Stored::F64(decode(bytes, origin)?),
        "i1" => Stored::I8(decode(bytes, origin)?),
        "i2" => Stored::I16(decode(bytes, origin)?),
        "i4" => Stored::I32(decode(bytes, origin)?),
        "i8" => Stored::I64(decode(bytes, origin)?),
        "u1" => Stored::U8(decode(bytes, origin)?),
        "u2" => Stored::U16(decode(bytes, origin)?),
        "u4" => Stored::U32(decode(bytes, origin)?),
        "u8" => Stored::U64(decode(bytes, origin)?),
        "b1" => {
            decode::<bool>(bytes, origin)?;
            Stored::Bool
        }
        _ => return Err(origin.err(format!("unsupported dtype `{descr}`"))),
    })
}

/// The width (code units) of a unicode dtype such as `<U15`.
fn unicode_width(descr: &str) -> Option<usize> {
    let rest = descr
        .strip_prefix('<')
        .or_else(|| descr.strip_prefix('|'))?;
    rest.strip_prefix('U')?.parse().ok()
}

/// Decode a little-endian fixed-width UTF-32 array (NumPy's `str_` dtype) into strings,
/// each with its NUL padding removed. Shape and length are checked before anything is
/// allocated from them.
fn decode_unicode(
    bytes: &[u8],
    data_start: usize,
    shape: &[usize],
    width: usize,
    descr: &str,
    origin: &Origin<'_>,
) -> Result<Stored> {
    let count = shape
        .iter()
        .try_fold(1usize, |acc, &d| acc.checked_mul(d))
        .ok_or_else(|| origin.err(format!("shape {shape:?} overflows")))?;
    let item = width
        .checked_mul(4)
        .filter(|&b| b > 0)
        .ok_or_else(|| origin.err(format!("unsupported dtype `{descr}`")))?;
    let data = &bytes[data_start..];
    if count.checked_mul(item) != Some(data.len()) {
        return Err(origin.err(format!(
            "shape {shape:?} of `{descr}` needs {count}×{item} data bytes, file has {}",
            data.len()
        )));
    }
    data.chunks_exact(item)
        .map(|s| {
            s.chunks_exact(4)
                .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .take_while(|&u| u != 0)
                .map(|u| {
                    char::from_u32(u).ok_or_else(|| {
                        origin.err(format!("invalid code point {u:#x} in `{descr}`"))
                    })
                })
                .collect::<Result<String>>()
        })
        .collect::<Result<Vec<String>>>()
        .map(Stored::Str)
}

/// Item size of the dtypes we decode: `<`/`>`/`|` byte order, then kind and size.
fn dtype_size(descr: &str) -> Option<usize> {
    let (order, code) = (descr.get(..1)?, descr.get(1..)?);
    if !matches!(order, "<" | ">" | "|") {
        return None;
    }
    match code {
        "f4" | "i4" | "u4" => Some(4),
        "f8" | "i8" | "u8" => Some(8),
        "i2" | "u2" => Some(2),
        "i1" | "u1" | "b1" => Some(1),
        _ => None,
    }
}

fn decode<A: ReadableElement>(bytes: &[u8], origin: &Origin<'_>) -> Result<ArrayD<A>> {
    ArrayD::<A>::read_npy(bytes).map_err(|e| origin.err(format!("bad .npy data: {e}")))
}

/// A value to store in an `.npz` archive.
#[derive(Clone, Debug, PartialEq)]
pub enum NpzValue {
    F32(ArrayD<f32>),
    F64(ArrayD<f64>),
    I32(ArrayD<i32>),
    I64(ArrayD<i64>),
    U32(ArrayD<u32>),
}

/// Write named arrays as a compressed `.npz` (readable by `numpy.load`). Atomic.
pub fn write_npz(path: impl AsRef<Path>, arrays: &[(&str, NpzValue)]) -> Result<()> {
    let path = path.as_ref();
    let mut npz = NpzWriter::new_compressed(Cursor::new(Vec::new()));
    for (name, value) in arrays {
        let added = match value {
            NpzValue::F32(a) => npz.add_array(*name, a),
            NpzValue::F64(a) => npz.add_array(*name, a),
            NpzValue::I32(a) => npz.add_array(*name, a),
            NpzValue::I64(a) => npz.add_array(*name, a),
            NpzValue::U32(a) => npz.add_array(*name, a),
        };
        added.map_err(|e| GeomError::format(path, format!("array `{name}`: {e}")))?;
    }
    let cursor = npz
        .finish()
        .map_err(|e| GeomError::format(path, format!("cannot finish npz: {e}")))?;
    super::write_atomic(path, &cursor.into_inner())
}

/// A `.npz` archive opened for reading arrays by name, converting dtypes on the way.
/// What an archive is read from: a file, or bytes held in memory (data built into the
/// binary).
trait NpzSource: Read + std::io::Seek + Send {}
impl<T: Read + std::io::Seek + Send> NpzSource for T {}

pub struct Npz {
    path: PathBuf,
    zip: zip::ZipArchive<Box<dyn NpzSource>>,
    /// Array names (entry names without `.npy`), in archive order.
    names: Vec<String>,
}

impl std::fmt::Debug for Npz {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Npz")
            .field("path", &self.path)
            .field("names", &self.names)
            .finish()
    }
}

impl Npz {
    /// Open an archive and list its arrays.
    pub fn open(path: impl AsRef<Path>) -> Result<Npz> {
        let path = path.as_ref().to_path_buf();
        let file = std::fs::File::open(&path).map_err(|e| GeomError::io(&path, e))?;
        Self::from_source(path, Box::new(std::io::BufReader::new(file)))
    }

    /// Read an archive held in memory; `name` stands for its path in error messages.
    pub fn from_bytes(name: impl Into<PathBuf>, bytes: &'static [u8]) -> Result<Npz> {
        Self::from_source(name.into(), Box::new(Cursor::new(bytes)))
    }

    fn from_source(path: PathBuf, source: Box<dyn NpzSource>) -> Result<Npz> {
        let mut zip = zip::ZipArchive::new(source)
            .map_err(|e| GeomError::format(&path, format!("not a valid .npz (zip): {e}")))?;
        let mut names = Vec::with_capacity(zip.len());
        for i in 0..zip.len() {
            let entry = zip
                .by_index(i)
                .map_err(|e| GeomError::format(&path, format!("bad zip entry {i}: {e}")))?;
            let name = entry
                .name()
                .map_err(|e| GeomError::format(&path, format!("bad zip entry {i} name: {e}")))?;
            names.push(name.strip_suffix(".npy").unwrap_or(&name).to_owned());
        }
        Ok(Npz { path, zip, names })
    }

    /// The archive's array names, in archive order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Array `name` as f64, from float32 or float64.
    pub fn f64(&mut self, name: &str) -> Result<ArrayD<f64>> {
        let stored = self.stored(name)?;
        stored
            .into_f64()
            .map_err(|s| self.err(name, format!("dtype {} is not a float type", s.dtype())))
    }

    /// Array `name` as f32, from float32 or float64 (rounded to nearest).
    pub fn f32(&mut self, name: &str) -> Result<ArrayD<f32>> {
        let stored = self.stored(name)?;
        stored
            .into_f32()
            .map_err(|s| self.err(name, format!("dtype {} is not a float type", s.dtype())))
    }

    /// Array `name` as i64, from any signed or unsigned integer dtype.
    pub fn i64(&mut self, name: &str) -> Result<ArrayD<i64>> {
        let stored = self.stored(name)?;
        stored.into_i64().map_err(|r| self.err(name, r))
    }

    /// Array `name` of NumPy unicode strings (`<U n`), flattened in C order.
    pub fn strings(&mut self, name: &str) -> Result<Vec<String>> {
        match self.stored(name)? {
            Stored::Str(v) => Ok(v),
            s => Err(self.err(name, format!("dtype {} is not a string type", s.dtype()))),
        }
    }

    /// The path (or the name given to [`Npz::from_bytes`]) errors are reported against.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn err(&self, name: &str, reason: impl std::fmt::Display) -> GeomError {
        Origin {
            file: &self.path,
            array: Some(name),
        }
        .err(reason)
    }

    fn stored(&mut self, name: &str) -> Result<Stored> {
        let index = self.names.iter().position(|n| n == name).ok_or_else(|| {
            self.err(
                name,
                format!("no such array (archive has {:?})", self.names),
            )
        })?;
        let origin = Origin {
            file: &self.path,
            array: Some(name),
        };
        let mut entry = self
            .zip
            .by_index(index)
            .map_err(|e| origin.err(format!("bad zip entry: {e}")))?;
        let declared = entry.size();
        if declared > MAX_NPZ_ARRAY_BYTES {
            return Err(origin.err(format!(
                "entry claims {declared} bytes, over the {MAX_NPZ_ARRAY_BYTES} limit"
            )));
        }
        // Reserve at most 64 MiB up front: the size field of a corrupted archive lies.
        let mut bytes = Vec::with_capacity(declared.min(64 << 20) as usize);
        // `take` bounds what a lying size field can make us inflate.
        entry
            .by_ref()
            .take(declared + 1)
            .read_to_end(&mut bytes)
            .map_err(|e| origin.err(format!("cannot decompress: {e}")))?;
        if bytes.len() as u64 != declared {
            return Err(origin.err(format!(
                "entry declares {declared} bytes but holds {}",
                bytes.len()
            )));
        }
        drop(entry);
        parse_npy(&bytes, &origin)
    }
}
