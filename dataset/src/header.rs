//! The `.npy` header: `\x93NUMPY`, version, header length, then a Python dict literal
//! `{'descr': [...], 'fortran_order': False, 'shape': (n,), }` padded with spaces to a multiple
//! of 64 bytes (preamble included) and ended by `\n`, as the format specification asks.
//!
//! The reader parses the dict as a Python literal (not by string comparison), so files that
//! NumPy itself wrote with `np.save` are read as well.

use super::{DatasetError, NpyType};
use std::path::Path;

const MAGIC: &[u8; 6] = b"\x93NUMPY";
/// Magic, two version bytes, the u16 header length.
const PREAMBLE_V1: usize = 10;
/// The format asks for the whole header to be a multiple of this (for aligned mmap).
const ALIGN: usize = 64;

fn dict(fields: &[(&str, NpyType)], count: u64) -> String {
    let descr: Vec<String> = fields
        .iter()
        .map(|(n, t)| format!("('{n}', '{}')", t.descr()))
        .collect();
    format!(
        "{{'descr': [{}], 'fortran_order': False, 'shape': ({count},), }}",
        descr.join(", ")
    )
}

/// Total header length (preamble included) that leaves room for any u64 record count, so the
/// header can be rewritten in place at `finish`.
pub(super) fn reserved_len(fields: &[(&str, NpyType)]) -> usize {
    let longest = dict(fields, u64::MAX).len() + 1 + PREAMBLE_V1;
    longest.div_ceil(ALIGN) * ALIGN
}

/// The header for `count` records, padded to exactly `total_len` bytes; `None` if it does not
/// fit (or `total_len` exceeds what a version 1.0 length field can say).
pub(super) fn encode(fields: &[(&str, NpyType)], count: u64, total_len: usize) -> Option<Vec<u8>> {
    let d = dict(fields, count);
    let header_len = total_len.checked_sub(PREAMBLE_V1)?;
    let header_len_u16 = u16::try_from(header_len).ok()?;
    if d.len() + 1 > header_len {
        return None;
    }
    let mut out = Vec::with_capacity(total_len);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&[1, 0]);
    out.extend_from_slice(&header_len_u16.to_le_bytes());
    out.extend_from_slice(d.as_bytes());
    out.resize(total_len - 1, b' ');
    out.push(b'\n');
    Some(out)
}

/// Checks the header of `bytes` against `fields` (of which the file must hold at least the
/// first `required`) and returns the record count, the number of fields the file holds, and
/// the data.
pub(super) fn decode<'a>(
    path: &Path,
    bytes: &'a [u8],
    fields: &[(&str, NpyType)],
    required: usize,
) -> Result<(u64, usize, &'a [u8]), DatasetError> {
    let bad = |reason: String| DatasetError::BadHeader {
        path: path.to_path_buf(),
        reason,
    };
    if bytes.len() < 8 || &bytes[..6] != MAGIC {
        return Err(DatasetError::NotNpy {
            path: path.to_path_buf(),
        });
    }
    let (major, minor) = (bytes[6], bytes[7]);
    let (len_bytes, start) = match (major, minor) {
        (1, 0) => (2, PREAMBLE_V1),
        (2, 0) | (3, 0) => (4, 12),
        _ => {
            return Err(DatasetError::UnsupportedVersion {
                path: path.to_path_buf(),
                major,
                minor,
            })
        }
    };
    if bytes.len() < start {
        return Err(bad("file ends inside the preamble".into()));
    }
    let header_len = bytes[8..8 + len_bytes]
        .iter()
        .rev()
        .fold(0usize, |acc, &b| (acc << 8) | b as usize);
    let end = start
        .checked_add(header_len)
        .filter(|&e| e <= bytes.len())
        .ok_or_else(|| {
            bad(format!(
                "header length {header_len} runs past the end of the file"
            ))
        })?;
    let text =
        std::str::from_utf8(&bytes[start..end]).map_err(|_| bad("header is not text".into()))?;
    let value = Parser::new(text)
        .parse_all()
        .map_err(|e| bad(format!("{e} in {:?}", text.trim_end())))?;
    let Value::Dict(entries) = value else {
        return Err(bad("header is not a dict".into()));
    };
    let get = |key: &str| {
        entries
            .iter()
            .find(|(k, _)| matches!(k, Value::Str(s) if s == key))
            .map(|(_, v)| v)
            .ok_or_else(|| bad(format!("no '{key}' key")))
    };
    let present = check_descr(path, get("descr")?, fields, required)?;
    match get("fortran_order")? {
        Value::Bool(false) => {}
        Value::Bool(true) => {
            return Err(DatasetError::FortranOrder {
                path: path.to_path_buf(),
            })
        }
        other => return Err(bad(format!("fortran_order is {other}, not a bool"))),
    }
    let shape = get("shape")?;
    let count = match shape {
        Value::Tuple(dims) if dims.len() == 1 => match dims[0] {
            Value::Int(Some(n)) => Some(n),
            _ => None,
        },
        _ => None,
    }
    .ok_or_else(|| DatasetError::BadShape {
        path: path.to_path_buf(),
        shape: shape.to_string(),
    })?;
    Ok((count, present, &bytes[end..]))
}

/// The number of fields the file holds: `fields` in order, at least `required` of them.
fn check_descr(
    path: &Path,
    descr: &Value,
    fields: &[(&str, NpyType)],
    required: usize,
) -> Result<usize, DatasetError> {
    let mismatch = |reason: String| DatasetError::DtypeMismatch {
        path: path.to_path_buf(),
        reason,
    };
    let Value::List(items) = descr else {
        return Err(mismatch(format!(
            "descr is {descr}, not a structured dtype (a list of fields)"
        )));
    };
    for (i, item) in items.iter().enumerate() {
        let found = match item {
            Value::Tuple(t) if t.len() == 2 => match (&t[0], &t[1]) {
                (Value::Str(n), Value::Str(ty)) => (n.as_str(), ty.as_str()),
                _ => return Err(mismatch(format!("field {i} is {item}, not a scalar field"))),
            },
            _ => return Err(mismatch(format!("field {i} is {item}, not a scalar field"))),
        };
        let Some(&(name, ty)) = fields.get(i) else {
            return Err(mismatch(format!(
                "the file has {} fields, the record type {}; first extra: {item}",
                items.len(),
                fields.len()
            )));
        };
        if found != (name, ty.descr()) {
            return Err(mismatch(format!(
                "field {i} is {item}, expected ('{name}', '{}')",
                ty.descr()
            )));
        }
    }
    if items.len() < required {
        return Err(mismatch(format!(
            "the file has {} fields, the record type {} ({required} in its first version); first missing: '{}'",
            items.len(),
            fields.len(),
            fields[items.len()].0
        )));
    }
    Ok(items.len())
}

/// The subset of Python literals a `.npy` header uses.
#[derive(Debug, PartialEq)]
enum Value {
    Str(String),
    /// Integer (`None` if it does not fit a u64, e.g. negative).
    Int(Option<u64>),
    Bool(bool),
    Tuple(Vec<Value>),
    List(Vec<Value>),
    Dict(Vec<(Value, Value)>),
}

impl std::fmt::Display for Value {
    /// Python-like, for error messages.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let join = |f: &mut std::fmt::Formatter<'_>, v: &[Value]| -> std::fmt::Result {
            for (i, x) in v.iter().enumerate() {
                write!(f, "{}{x}", if i > 0 { ", " } else { "" })?;
            }
            Ok(())
        };
        match self {
            Value::Str(s) => write!(f, "'{s}'"),
            Value::Int(Some(n)) => write!(f, "{n}"),
            Value::Int(None) => f.write_str("<out-of-range integer>"),
            Value::Bool(b) => f.write_str(if *b { "True" } else { "False" }),
            Value::Tuple(v) => {
                f.write_str("(")?;
                join(f, v)?;
                f.write_str(if v.len() == 1 { ",)" } else { ")" })
            }
            Value::List(v) => {
                f.write_str("[")?;
                join(f, v)?;
                f.write_str("]")
            }
            Value::Dict(_) => f.write_str("{...}"),
        }
    }
}

struct Parser<'a> {
    s: &'a [u8],
    i: usize,
}

impl<'a> Parser<'a> {
    fn new(s: &'a str) -> Self {
        Self {
            s: s.as_bytes(),
            i: 0,
        }
    }

    fn parse_all(mut self) -> Result<Value, String> {
        let v = self.value()?;
        self.ws();
        if self.i != self.s.len() {
            return Err(format!("unexpected text at byte {}", self.i));
        }
        Ok(v)
    }

    fn ws(&mut self) {
        while self.i < self.s.len() && self.s[self.i].is_ascii_whitespace() {
            self.i += 1;
        }
    }

    fn peek(&mut self) -> Option<u8> {
        self.ws();
        self.s.get(self.i).copied()
    }

    fn eat(&mut self, c: u8) -> bool {
        if self.peek() == Some(c) {
            self.i += 1;
            true
        } else {
            false
        }
    }

    /// Items up to `close`, separated by commas, a trailing comma allowed.
    fn seq(
        &mut self,
        close: u8,
        mut item: impl FnMut(&mut Self) -> Result<(), String>,
    ) -> Result<(), String> {
        loop {
            if self.eat(close) {
                return Ok(());
            }
            item(self)?;
            if !self.eat(b',') {
                return if self.eat(close) {
                    Ok(())
                } else {
                    Err(format!(
                        "expected ',' or '{}' at byte {}",
                        close as char, self.i
                    ))
                };
            }
        }
    }

    fn value(&mut self) -> Result<Value, String> {
        match self.peek() {
            Some(q @ (b'\'' | b'"')) => {
                self.i += 1;
                let start = self.i;
                while self.i < self.s.len() && self.s[self.i] != q {
                    self.i += 1;
                }
                if self.i == self.s.len() {
                    return Err("unterminated string".into());
                }
                let text = String::from_utf8_lossy(&self.s[start..self.i]).into_owned();
                self.i += 1;
                Ok(Value::Str(text))
            }
            Some(b'(') | Some(b'[') => {
                let open = self.s[self.i];
                self.i += 1;
                let mut items = Vec::new();
                self.seq(if open == b'(' { b')' } else { b']' }, |p| {
                    items.push(p.value()?);
                    Ok(())
                })?;
                Ok(if open == b'(' {
                    Value::Tuple(items)
                } else {
                    Value::List(items)
                })
            }
            Some(b'{') => {
                self.i += 1;
                let mut entries = Vec::new();
                self.seq(b'}', |p| {
                    let k = p.value()?;
                    if !p.eat(b':') {
                        return Err(format!("expected ':' at byte {}", p.i));
                    }
                    entries.push((k, p.value()?));
                    Ok(())
                })?;
                Ok(Value::Dict(entries))
            }
            Some(c) if c.is_ascii_alphanumeric() || c == b'-' => {
                let start = self.i;
                while self.i < self.s.len()
                    && (self.s[self.i].is_ascii_alphanumeric() || self.s[self.i] == b'-')
                {
                    self.i += 1;
                }
                let word = std::str::from_utf8(&self.s[start..self.i]).unwrap_or("");
                match word {
                    "True" => Ok(Value::Bool(true)),
                    "False" => Ok(Value::Bool(false)),
                    w if w.bytes().all(|b| b.is_ascii_digit() || b == b'-') => {
                        Ok(Value::Int(w.parse().ok()))
                    }
                    w => Err(format!("unexpected word {w:?}")),
                }
            }
            Some(c) => Err(format!("unexpected {:?} at byte {}", c as char, self.i)),
            None => Err("header ends early".into()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const F: &[(&str, NpyType)] = &[("cycle", NpyType::U64), ("x_m", NpyType::F64)];

    #[test]
    fn header_is_aligned_newline_terminated_and_rewritable_in_place() {
        let len = reserved_len(F);
        assert_eq!(len % ALIGN, 0);
        for count in [0, 7, u64::MAX] {
            let h = encode(F, count, len).unwrap();
            assert_eq!(h.len(), len);
            assert_eq!(*h.last().unwrap(), b'\n');
            let (n, _, data) = decode(Path::new("t.npy"), &h, F, F.len()).unwrap();
            assert_eq!((n, data.len()), (count, 0));
        }
    }

    #[test]
    fn parses_what_numpy_writes() {
        let text = "{'descr': [('cycle', '<u8'), ('x_m', '<f8')], 'fortran_order': False, 'shape': (3,), }   \n";
        let mut bytes = MAGIC.to_vec();
        bytes.extend_from_slice(&[1, 0]);
        bytes.extend_from_slice(&(text.len() as u16).to_le_bytes());
        bytes.extend_from_slice(text.as_bytes());
        let (n, _, _) = decode(Path::new("t.npy"), &bytes, F, F.len()).unwrap();
        assert_eq!(n, 3);
    }
}
