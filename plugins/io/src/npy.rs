//! A small, strict reader and writer for NumPy's `.npy` format, limited to
//! what images need: 2-D arrays in C order of `u1`, `u2`, `f4` or `f8`.
//!
//! Hand-written rather than a dependency because the format is tiny and the
//! reader must be robust against hostile files: the header is parsed as
//! the Python literal it is (not by searching for substrings), its size is
//! bounded, the shape is checked before any pixel memory is allocated, and
//! a short file is reported as truncated instead of being read past.
//!
//! It is the one `.npy` reader of the tree: the `load` operator reads with
//! it, and so do the tools that exchange arrays with numpy (the oracle
//! fixtures' test support, the imageproc benchmark peer). They compile this
//! file into themselves (`#[path]`) rather than depend on the plugin crate,
//! whose unmangled entry symbol would clash with another plugin's in a test
//! binary, so it uses nothing but std. The API: [`read_file`] (or [`decode`]
//! for bytes in memory) gives the [`Header`] and the [`Data`], exactly as
//! stored; [`read_header`] then [`read_data`] do the same from a stream, so
//! that a caller can refuse an array by its shape before reading its data;
//! [`encode`] writes an array as `np.save` does.
//!
//! Format (<https://numpy.org/doc/stable/reference/generated/numpy.lib.format.html>):
//! the magic `\x93NUMPY`, a major and minor version byte, the header length
//! (`u16` little-endian for version 1, `u32` for versions 2 and 3), then an
//! ASCII (version 3: UTF-8) Python dict literal with exactly the keys
//! `descr`, `fortran_order` and `shape`, padded with spaces and a newline,
//! then the raw data.

use std::io::Read;
use std::path::Path;

/// The file signature.
pub const MAGIC: &[u8; 6] = b"\x93NUMPY";

/// Largest header accepted (NumPy itself refuses headers over 10 000 bytes
/// by default); a 2-D image header is well under 128 bytes.
pub const MAX_HEADER_LEN: usize = 65_536;

/// Element types this module reads and writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dtype {
    /// `u1`: unsigned 8-bit.
    U8,
    /// `u2`: unsigned 16-bit.
    U16,
    /// `f4`: 32-bit float.
    F32,
    /// `f8`: 64-bit float.
    F64,
}

impl Dtype {
    /// Bytes per element.
    pub fn size(self) -> usize {
        match self {
            Dtype::U8 => 1,
            Dtype::U16 => 2,
            Dtype::F32 => 4,
            Dtype::F64 => 8,
        }
    }

    /// The little-endian descriptor NumPy writes (`<f4`, `|u1`).
    pub fn descr(self) -> &'static str {
        match self {
            Dtype::U8 => "|u1",
            Dtype::U16 => "<u2",
            Dtype::F32 => "<f4",
            Dtype::F64 => "<f8",
        }
    }
}

/// The supported descriptors, for messages.
pub const SUPPORTED_DTYPES: &str = "'|u1', '<u2', '<f4', '<f8' (big-endian '>u2', '>f4', '>f8' also read)";

/// A parsed and validated header of a 2-D C-order array.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Header {
    /// Element type.
    pub dtype: Dtype,
    /// Whether the data are big-endian.
    pub big_endian: bool,
    /// Rows (the first axis).
    pub height: usize,
    /// Columns (the second axis).
    pub width: usize,
}

impl Header {
    /// Number of elements.
    pub fn len(&self) -> usize {
        self.height * self.width
    }

    /// Whether the array has no elements (never true for a parsed header).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Bytes of data after the header.
    pub fn data_bytes(&self) -> usize {
        self.len() * self.dtype.size()
    }
}

/// The elements of an array, row-major, in the type they are stored in
/// (native byte order).
#[derive(Debug, Clone, PartialEq)]
pub enum Data {
    /// From `u1`.
    U8(Vec<u8>),
    /// From `u2`.
    U16(Vec<u16>),
    /// From `f4`.
    F32(Vec<f32>),
    /// From `f8`.
    F64(Vec<f64>),
}

impl Data {
    /// Every element as `f64` (exact for all four types).
    pub fn to_f64(&self) -> Vec<f64> {
        match self {
            Data::U8(v) => v.iter().map(|&x| f64::from(x)).collect(),
            Data::U16(v) => v.iter().map(|&x| f64::from(x)).collect(),
            Data::F32(v) => v.iter().map(|&x| f64::from(x)).collect(),
            Data::F64(v) => v.clone(),
        }
    }
}

/// Reads and validates the magic, version and header.
///
/// Errors are phrases meant to follow a file name (`"is not a .npy file
/// (bad magic)"`).
pub fn read_header<R: Read>(r: &mut R) -> Result<Header, String> {
    let mut lead = [0u8; 8];
    read_full(r, &mut lead).map_err(|got| {
        if got >= 6 && lead[..6] == *MAGIC {
            "is truncated inside the .npy preamble".to_string()
        } else {
            "is not a .npy file (too short for the magic)".to_string()
        }
    })?;
    if lead[..6] != *MAGIC {
        return Err("is not a .npy file (bad magic)".to_string());
    }
    let (major, minor) = (lead[6], lead[7]);
    let header_len = match major {
        1 => {
            let mut n = [0u8; 2];
            read_full(r, &mut n).map_err(|_| "is truncated inside the .npy preamble".to_string())?;
            usize::from(u16::from_le_bytes(n))
        }
        2 | 3 => {
            let mut n = [0u8; 4];
            read_full(r, &mut n).map_err(|_| "is truncated inside the .npy preamble".to_string())?;
            u32::from_le_bytes(n) as usize
        }
        _ => {
            return Err(format!(
                "has unsupported .npy format version {major}.{minor} (1.0 to 3.0 are read)"
            ))
        }
    };
    if header_len > MAX_HEADER_LEN {
        return Err(format!(
            "has a {header_len}-byte .npy header, more than the {MAX_HEADER_LEN} bytes accepted"
        ));
    }
    let mut text = vec![0u8; header_len];
    read_full(r, &mut text).map_err(|got| {
        format!("is truncated: the .npy header should be {header_len} bytes, the file has {got}")
    })?;
    let text = if major == 3 {
        String::from_utf8(text).map_err(|_| "has a .npy header that is not UTF-8".to_string())?
    } else {
        if !text.is_ascii() {
            return Err("has a .npy header that is not ASCII".to_string());
        }
        String::from_utf8(text).map_err(|_| "has a .npy header that is not ASCII".to_string())?
    };
    parse_header(&text)
}

/// Reads the data that follow a header. Never allocates much more than the
/// file actually holds, so a header that promises a huge array in a short
/// file fails cheaply as truncated.
pub fn read_data<R: Read>(r: &mut R, header: &Header) -> Result<Data, String> {
    let expected = header.data_bytes();
    let mut bytes = Vec::with_capacity(expected.min(1 << 24));
    r.take(expected as u64)
        .read_to_end(&mut bytes)
        .map_err(|e| format!("could not be read: {e}"))?;
    if bytes.len() < expected {
        return Err(format!(
            "is truncated: a {}x{} {} array needs {expected} bytes of data, the file has {}",
            header.height,
            header.width,
            header.dtype.descr(),
            bytes.len()
        ));
    }
    let be = header.big_endian;
    Ok(match header.dtype {
        Dtype::U8 => Data::U8(bytes),
        Dtype::U16 => Data::U16(
            bytes
                .chunks_exact(2)
                .map(|c| {
                    let b = [c[0], c[1]];
                    if be {
                        u16::from_be_bytes(b)
                    } else {
                        u16::from_le_bytes(b)
                    }
                })
                .collect(),
        ),
        Dtype::F32 => Data::F32(
            bytes
                .chunks_exact(4)
                .map(|c| {
                    let b = [c[0], c[1], c[2], c[3]];
                    if be {
                        f32::from_be_bytes(b)
                    } else {
                        f32::from_le_bytes(b)
                    }
                })
                .collect(),
        ),
        Dtype::F64 => Data::F64(
            bytes
                .chunks_exact(8)
                .map(|c| {
                    let b: [u8; 8] = c.try_into().expect("chunks of 8");
                    if be {
                        f64::from_be_bytes(b)
                    } else {
                        f64::from_le_bytes(b)
                    }
                })
                .collect(),
        ),
    })
}

/// Reads a whole array from memory (header and data).
pub fn decode(bytes: &[u8]) -> Result<(Header, Data), String> {
    let mut r = bytes;
    let header = read_header(&mut r)?;
    let data = read_data(&mut r, &header)?;
    Ok((header, data))
}

/// Reads a whole `.npy` file. Errors name the file: `"a.npy is truncated:
/// ..."`, `"cannot read a.npy: ..."`.
pub fn read_file(path: &Path) -> Result<(Header, Data), String> {
    let file = std::fs::File::open(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let mut r = std::io::BufReader::new(file);
    let named = |e: String| format!("{} {e}", path.display());
    let header = read_header(&mut r).map_err(named)?;
    let data = read_data(&mut r, &header).map_err(named)?;
    Ok((header, data))
}

/// `read_exact` that reports how many bytes it got before the end.
fn read_full<R: Read>(r: &mut R, buf: &mut [u8]) -> Result<(), usize> {
    let mut got = 0;
    while got < buf.len() {
        match r.read(&mut buf[got..]) {
            Ok(0) => return Err(got),
            Ok(n) => got += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(_) => return Err(got),
        }
    }
    Ok(())
}

/// A value of the header's Python literal.
#[derive(Debug, Clone, PartialEq)]
enum Lit {
    Str(String),
    Int(u64),
    Bool(bool),
    None,
    Seq(Vec<Lit>),
    Dict(Vec<(String, Lit)>),
}

struct Parser<'a> {
    s: &'a [u8],
    pos: usize,
}

impl Parser<'_> {
    fn skip_ws(&mut self) {
        while self.pos < self.s.len() && self.s[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
    }

    fn peek(&mut self) -> Option<u8> {
        self.skip_ws();
        self.s.get(self.pos).copied()
    }

    fn expect(&mut self, c: u8) -> Result<(), String> {
        match self.peek() {
            Some(x) if x == c => {
                self.pos += 1;
                Ok(())
            }
            Some(x) => Err(format!(
                "expected '{}' at byte {}, found '{}'",
                c as char, self.pos, x as char
            )),
            None => Err(format!("expected '{}' at the end", c as char)),
        }
    }

    fn value(&mut self, depth: usize) -> Result<Lit, String> {
        if depth > 8 {
            return Err("nested too deeply".to_string());
        }
        match self.peek() {
            Some(q @ (b'\'' | b'"')) => self.string(q).map(Lit::Str),
            Some(b'(') => self.seq(b')', depth).map(Lit::Seq),
            Some(b'[') => self.seq(b']', depth).map(Lit::Seq),
            Some(b'{') => self.dict(depth).map(Lit::Dict),
            Some(c) if c.is_ascii_digit() => self.int().map(Lit::Int),
            Some(c) if c.is_ascii_alphabetic() => {
                let start = self.pos;
                while self.pos < self.s.len() && self.s[self.pos].is_ascii_alphanumeric() {
                    self.pos += 1;
                }
                match &self.s[start..self.pos] {
                    b"True" => Ok(Lit::Bool(true)),
                    b"False" => Ok(Lit::Bool(false)),
                    b"None" => Ok(Lit::None),
                    other => Err(format!("unexpected name '{}'", String::from_utf8_lossy(other))),
                }
            }
            Some(c) => Err(format!("unexpected '{}' at byte {}", c as char, self.pos)),
            None => Err("unexpected end".to_string()),
        }
    }

    fn string(&mut self, quote: u8) -> Result<String, String> {
        self.pos += 1;
        let mut out = Vec::new();
        while let Some(&c) = self.s.get(self.pos) {
            self.pos += 1;
            match c {
                b'\\' => {
                    let &e = self.s.get(self.pos).ok_or("unterminated string")?;
                    self.pos += 1;
                    out.push(e);
                }
                c if c == quote => {
                    return String::from_utf8(out).map_err(|_| "string is not UTF-8".to_string());
                }
                c => out.push(c),
            }
        }
        Err("unterminated string".to_string())
    }

    fn int(&mut self) -> Result<u64, String> {
        let start = self.pos;
        while self.pos < self.s.len() && self.s[self.pos].is_ascii_digit() {
            self.pos += 1;
        }
        let digits = std::str::from_utf8(&self.s[start..self.pos]).expect("ASCII digits");
        // Python 2 wrote long integers with an `L` suffix.
        if self.s.get(self.pos) == Some(&b'L') {
            self.pos += 1;
        }
        digits
            .parse()
            .map_err(|_| format!("integer {digits} is too large"))
    }

    fn seq(&mut self, close: u8, depth: usize) -> Result<Vec<Lit>, String> {
        self.pos += 1;
        let mut items = Vec::new();
        loop {
            if self.peek() == Some(close) {
                self.pos += 1;
                return Ok(items);
            }
            items.push(self.value(depth + 1)?);
            match self.peek() {
                Some(b',') => self.pos += 1,
                Some(c) if c == close => {}
                _ => {
                    return Err(format!(
                        "expected ',' or '{}' at byte {}",
                        close as char, self.pos
                    ))
                }
            }
        }
    }

    fn dict(&mut self, depth: usize) -> Result<Vec<(String, Lit)>, String> {
        self.pos += 1;
        let mut entries = Vec::new();
        loop {
            match self.peek() {
                Some(b'}') => {
                    self.pos += 1;
                    return Ok(entries);
                }
                Some(q @ (b'\'' | b'"')) => {
                    let key = self.string(q)?;
                    self.expect(b':')?;
                    let value = self.value(depth + 1)?;
                    entries.push((key, value));
                }
                _ => return Err(format!("expected a string key at byte {}", self.pos)),
            }
            match self.peek() {
                Some(b',') => self.pos += 1,
                Some(b'}') => {}
                _ => return Err(format!("expected ',' or '}}' at byte {}", self.pos)),
            }
        }
    }
}

/// Parses and validates the header dict text.
fn parse_header(text: &str) -> Result<Header, String> {
    let bad = |why: String| format!("has a malformed .npy header ({why}): {}", text.trim_end());
    let mut p = Parser {
        s: text.as_bytes(),
        pos: 0,
    };
    let lit = p.value(0).map_err(bad)?;
    if p.peek().is_some() {
        return Err(bad(format!("unexpected text after the dict at byte {}", p.pos)));
    }
    let Lit::Dict(entries) = lit else {
        return Err(bad("not a dict".to_string()));
    };
    let mut descr = None;
    let mut fortran = None;
    let mut shape = None;
    for (key, value) in entries {
        let slot = match key.as_str() {
            "descr" => &mut descr,
            "fortran_order" => &mut fortran,
            "shape" => &mut shape,
            other => return Err(bad(format!("unexpected key '{other}'"))),
        };
        if slot.replace(value).is_some() {
            return Err(bad(format!("key '{key}' appears twice")));
        }
    }
    let (Some(descr), Some(fortran), Some(shape)) = (descr, fortran, shape) else {
        return Err(bad(
            "it needs the keys 'descr', 'fortran_order' and 'shape'".to_string()
        ));
    };
    let descr = match descr {
        Lit::Str(s) => s,
        Lit::Seq(_) => {
            return Err(
                "holds a structured (record) array, which is not an image; supported dtypes: ".to_string()
                    + SUPPORTED_DTYPES,
            )
        }
        other => return Err(bad(format!("'descr' is {other:?}"))),
    };
    let (dtype, big_endian) = parse_descr(&descr)?;
    match fortran {
        Lit::Bool(false) => {}
        Lit::Bool(true) => {
            return Err(
                "is in Fortran (column-major) order; save it in C order, e.g. with \
                        np.save(path, np.ascontiguousarray(a))"
                    .to_string(),
            )
        }
        other => return Err(bad(format!("'fortran_order' is {other:?}"))),
    }
    let Lit::Seq(dims) = shape else {
        return Err(bad("'shape' is not a tuple".to_string()));
    };
    let dims: Vec<u64> = dims
        .into_iter()
        .map(|d| match d {
            Lit::Int(n) => Ok(n),
            other => Err(bad(format!("shape entry {other:?}"))),
        })
        .collect::<Result<_, _>>()?;
    let [h, w] = dims[..] else {
        return Err(format!(
            "holds a {}-D array of shape {dims:?}; an image must be 2-D (height, width)",
            dims.len()
        ));
    };
    if h == 0 || w == 0 {
        return Err(format!("holds an empty {h}x{w} array"));
    }
    let (Ok(height), Ok(width)) = (usize::try_from(h), usize::try_from(w)) else {
        return Err(format!("holds a {h}x{w} array, too large for this machine"));
    };
    if height
        .checked_mul(width)
        .and_then(|n| n.checked_mul(dtype.size()))
        .is_none()
    {
        return Err(format!("holds a {h}x{w} array, too large for this machine"));
    }
    Ok(Header {
        dtype,
        big_endian,
        height,
        width,
    })
}

fn parse_descr(descr: &str) -> Result<(Dtype, bool), String> {
    let unsupported =
        || format!("has dtype '{descr}', which is not supported; supported dtypes: {SUPPORTED_DTYPES}");
    let (order, code) = match descr.as_bytes().first() {
        Some(b'<' | b'>' | b'|' | b'=') => (descr.as_bytes()[0], &descr[1..]),
        _ => (b'=', descr),
    };
    let dtype = match code {
        "u1" | "B" => Dtype::U8,
        "u2" => Dtype::U16,
        "f4" => Dtype::F32,
        "f8" => Dtype::F64,
        _ => return Err(unsupported()),
    };
    let big_endian = match (order, dtype) {
        (_, Dtype::U8) => false,
        (b'<', _) => false,
        (b'>', _) => true,
        // `|` is "not applicable" and makes no sense for multi-byte types.
        (b'|', _) => return Err(unsupported()),
        // `=` is the writer's native order; NumPy writes '<' or '>' itself,
        // so this only comes from other writers, which are little-endian in
        // practice.
        _ => cfg!(target_endian = "big"),
    };
    Ok((dtype, big_endian))
}

/// An element type that can be written.
pub trait Element: Copy {
    /// Its type.
    const DTYPE: Dtype;
    /// Appends its little-endian bytes.
    fn put(self, out: &mut Vec<u8>);
}

impl Element for u8 {
    const DTYPE: Dtype = Dtype::U8;
    fn put(self, out: &mut Vec<u8>) {
        out.push(self);
    }
}

impl Element for u16 {
    const DTYPE: Dtype = Dtype::U16;
    fn put(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
}

impl Element for f32 {
    const DTYPE: Dtype = Dtype::F32;
    fn put(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
}

impl Element for f64 {
    const DTYPE: Dtype = Dtype::F64;
    fn put(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
}

/// Encodes a `height × width` array given row-major, as NumPy's `np.save`
/// would (format 1.0, header padded to a multiple of 64 bytes).
pub fn encode<T: Element>(width: usize, height: usize, values: impl IntoIterator<Item = T>) -> Vec<u8> {
    let dict = format!(
        "{{'descr': '{}', 'fortran_order': False, 'shape': ({height}, {width}), }}",
        T::DTYPE.descr()
    );
    // magic (6) + version (2) + length (2) + dict + padding + '\n'.
    let unpadded = 10 + dict.len() + 1;
    let header_len = dict.len() + 1 + (64 - unpadded % 64) % 64;
    let mut out = Vec::with_capacity(10 + header_len + width * height * T::DTYPE.size());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&[1, 0]);
    out.extend_from_slice(&(header_len as u16).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out.resize(10 + header_len - 1, b' ');
    out.push(b'\n');
    let start = out.len();
    for v in values {
        v.put(&mut out);
    }
    debug_assert_eq!(out.len() - start, width * height * T::DTYPE.size());
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A file with a hand-written header and `data` after it.
    fn with_header(major: u8, dict: &str, data: &[u8]) -> Vec<u8> {
        let mut out = MAGIC.to_vec();
        out.extend_from_slice(&[major, 0]);
        if major == 1 {
            out.extend_from_slice(&(dict.len() as u16).to_le_bytes());
        } else {
            out.extend_from_slice(&(dict.len() as u32).to_le_bytes());
        }
        out.extend_from_slice(dict.as_bytes());
        out.extend_from_slice(data);
        out
    }

    fn err(bytes: &[u8]) -> String {
        decode(bytes).unwrap_err()
    }

    #[test]
    fn round_trips() {
        let bytes = encode(3, 2, [1u8, 2, 3, 4, 5, 255]);
        // A 64-byte aligned header, then 6 bytes of data.
        assert_eq!(bytes.len() % 64, 6);
        let (h, d) = decode(&bytes).unwrap();
        assert_eq!((h.height, h.width, h.dtype), (2, 3, Dtype::U8));
        assert_eq!(d, Data::U8(vec![1, 2, 3, 4, 5, 255]));

        let (h, d) = decode(&encode(2, 1, [7u16, 65535])).unwrap();
        assert_eq!((h.dtype, d), (Dtype::U16, Data::U16(vec![7, 65535])));

        let values = [0.5f32, -1.25, f32::INFINITY, 1e-30];
        let (h, d) = decode(&encode(1, 4, values)).unwrap();
        assert_eq!((h.height, h.width), (4, 1));
        assert_eq!(d, Data::F32(values.to_vec()));

        let (h, d) = decode(&encode(2, 2, [0.1f64, 0.2, 0.3, 1e300])).unwrap();
        assert_eq!(h.dtype, Dtype::F64);
        assert_eq!(d, Data::F64(vec![0.1, 0.2, 0.3, 1e300]));
        assert_eq!(d.to_f64(), vec![0.1, 0.2, 0.3, 1e300]);
        assert_eq!(Data::F32(vec![0.5, -2.0]).to_f64(), vec![0.5, -2.0]);
        assert_eq!(Data::U16(vec![65535]).to_f64(), vec![65535.0]);
    }

    #[test]
    fn files_are_read_and_their_errors_name_them() {
        let dir = std::env::temp_dir().join(format!("mmpipe-npy-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("a.npy");
        std::fs::write(&path, encode(2, 1, [1.5f32, -2.0])).unwrap();
        let (h, d) = read_file(&path).unwrap();
        assert_eq!((h.width, h.height, d), (2, 1, Data::F32(vec![1.5, -2.0])));
        let mut short = encode(2, 1, [1.5f32, -2.0]);
        short.truncate(short.len() - 1);
        std::fs::write(&path, short).unwrap();
        let e = read_file(&path).unwrap_err();
        assert!(e.starts_with(&format!("{} is truncated", path.display())), "{e}");
        let e = read_file(&dir.join("none.npy")).unwrap_err();
        assert!(e.starts_with("cannot read ") && e.contains("none.npy"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn header_is_padded_like_numpy() {
        let bytes = encode(192, 192, vec![0.0f32; 192 * 192]);
        let header_len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
        assert_eq!((10 + header_len) % 64, 0);
        assert_eq!(bytes[10 + header_len - 1], b'\n');
        let text = std::str::from_utf8(&bytes[10..10 + header_len]).unwrap();
        assert!(text.starts_with("{'descr': '<f4', 'fortran_order': False, 'shape': (192, 192), }"));
    }

    #[test]
    fn reads_numpy_headers() {
        // What np.save writes, byte for byte (the fixtures' header).
        let dict = "{'descr': '<f4', 'fortran_order': False, 'shape': (1, 2), }                                                          \n";
        let data: Vec<u8> = [1.5f32, 2.5].iter().flat_map(|v| v.to_le_bytes()).collect();
        let (h, d) = decode(&with_header(1, dict, &data)).unwrap();
        assert_eq!((h.height, h.width), (1, 2));
        assert_eq!(d, Data::F32(vec![1.5, 2.5]));
        // Version 2, double quotes, other key order, Python 2 longs.
        let dict = "{\"shape\": (1L, 1L), \"fortran_order\": False, \"descr\": \">u2\"}\n";
        let (h, d) = decode(&with_header(2, dict, &[0x01, 0x02])).unwrap();
        assert!(h.big_endian);
        assert_eq!(d, Data::U16(vec![0x0102]));
        // Version 3 and big-endian floats.
        let dict = "{'descr': '>f8', 'fortran_order': False, 'shape': (1, 1)}";
        let (_, d) = decode(&with_header(3, dict, &2.0f64.to_be_bytes())).unwrap();
        assert_eq!(d, Data::F64(vec![2.0]));
        // Trailing data is ignored, as np.load does.
        let dict = "{'descr': '|u1', 'fortran_order': False, 'shape': (1, 1), }";
        let (_, d) = decode(&with_header(1, dict, &[9, 9, 9])).unwrap();
        assert_eq!(d, Data::U8(vec![9]));
    }

    #[test]
    fn malformed_files_are_refused_clearly() {
        assert!(err(b"").contains("not a .npy file"));
        assert!(err(b"\x89PNG\r\n\x1a\n0000").contains("bad magic"));
        assert!(err(b"\x93NUMPY\x01").contains("truncated"));
        assert!(err(&with_header(4, "{}", &[])).contains("version 4.0"));
        // Header shorter than its stated length.
        let mut short = with_header(
            1,
            "{'descr': '|u1', 'fortran_order': False, 'shape': (1, 1), }",
            &[],
        );
        short.truncate(20);
        assert!(err(&short).contains("truncated"), "{}", err(&short));
        // Huge stated header length.
        let mut huge = MAGIC.to_vec();
        huge.extend_from_slice(&[2, 0]);
        huge.extend_from_slice(&u32::MAX.to_le_bytes());
        assert!(err(&huge).contains("more than"));

        let e = |dict: &str, data: &[u8]| err(&with_header(1, dict, data));
        assert!(e(
            "{'descr': '<f4', 'fortran_order': True, 'shape': (1, 1), }",
            &[0; 4]
        )
        .contains("Fortran"));
        assert!(e(
            "{'descr': '<f4', 'fortran_order': False, 'shape': (4,), }",
            &[0; 16]
        )
        .contains("1-D"));
        assert!(e(
            "{'descr': '<f4', 'fortran_order': False, 'shape': (1, 1, 3), }",
            &[0; 12]
        )
        .contains("3-D"));
        assert!(e("{'descr': '<f4', 'fortran_order': False, 'shape': (), }", &[0; 4]).contains("0-D"));
        assert!(e("{'descr': '<f4', 'fortran_order': False, 'shape': (0, 5), }", &[]).contains("empty"));
        assert!(e(
            "{'descr': '<i4', 'fortran_order': False, 'shape': (1, 1), }",
            &[0; 4]
        )
        .contains("'<i4'"));
        assert!(e(
            "{'descr': '|f4', 'fortran_order': False, 'shape': (1, 1), }",
            &[0; 4]
        )
        .contains("not supported"));
        assert!(e(
            "{'descr': [('a', '<f4')], 'fortran_order': False, 'shape': (1, 1), }",
            &[0; 4]
        )
        .contains("structured"));
        assert!(e("{'descr': '<f4', 'shape': (1, 1), }", &[0; 4]).contains("needs the keys"));
        assert!(e(
            "{'descr': '<f4', 'fortran_order': False, 'shape': (1, 1), 'x': 1}",
            &[0; 4]
        )
        .contains("unexpected key"));
        assert!(e(
            "{'descr': '<f4', 'descr': '<f4', 'fortran_order': False, 'shape': (1, 1)}",
            &[0; 4]
        )
        .contains("twice"));
        assert!(e(
            "{'descr': '<f4', 'fortran_order': False, 'shape': (1, 1)",
            &[0; 4]
        )
        .contains("malformed"));
        assert!(e("{'descr': '<f4, 'fortran_order': False}", &[]).contains("malformed"));
        assert!(e("[1, 2]", &[]).contains("not a dict"));
        assert!(e(
            "{'descr': '<f4', 'fortran_order': False, 'shape': (1, 1)} junk",
            &[]
        )
        .contains("after"));
        assert!(e("{'descr': '<f4', 'fortran_order': Nope, 'shape': (1, 1)}", &[]).contains("Nope"));
        assert!(e(
            "{'descr': '<f4', 'fortran_order': False, 'shape': (99999999999999999999, 1)}",
            &[]
        )
        .contains("too large"));
        assert!(e(
            "{'descr': '<f8', 'fortran_order': False, 'shape': (4294967296, 4294967296)}",
            &[]
        )
        .contains("too large"));
        assert!(e(&format!("{}{}", "(".repeat(50), ")".repeat(50)), &[]).contains("deeply"));

        // Data shorter than the shape needs.
        let t = e(
            "{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }",
            &[0; 10],
        );
        assert!(
            t.contains("truncated") && t.contains("24 bytes") && t.contains("has 10"),
            "{t}"
        );
        // A header promising a huge array in a tiny file fails without a huge allocation.
        let t = e(
            "{'descr': '<f8', 'fortran_order': False, 'shape': (100000, 100000), }",
            &[0; 8],
        );
        assert!(t.contains("truncated"), "{t}");
    }
}
