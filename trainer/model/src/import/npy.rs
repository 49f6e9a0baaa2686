//! Decoding one NumPy `.npy` array (format versions 1 to 3): the header's dtype, order and
//! shape, then the C-order data converted to the importer's element types.
use super::{bad, Result};

/// An array's elements, widened or narrowed to what the importer stores.
#[derive(Clone, Debug, PartialEq)]
pub enum Elements {
    /// Any float dtype (`f2`, `f4`, `f8`), as f32.
    Float(Vec<f32>),
    /// Any integer dtype, as i64 (a `u8` above `i64::MAX` is refused).
    Int(Vec<i64>),
    /// `bool` (`|b1`).
    Bool(Vec<bool>),
}

/// A decoded array: its shape (C order) and its elements.
#[derive(Clone, Debug, PartialEq)]
pub struct Array {
    /// Extent of each axis; the elements are `shape.iter().product()`.
    pub shape: Vec<usize>,
    /// The elements in C order.
    pub elements: Elements,
}

impl Array {
    /// Number of rows: the first axis (1 for a 0-d array).
    pub fn rows(&self) -> usize {
        self.shape.first().copied().unwrap_or(1)
    }

    /// Numbers per row: the product of the other axes (`usize::MAX` past it, which no row
    /// check accepts; an array of 0 rows can declare any other axes).
    pub fn width(&self) -> usize {
        self.shape
            .iter()
            .skip(1)
            .try_fold(1usize, |n, &d| n.checked_mul(d))
            .unwrap_or(usize::MAX)
    }

    /// The type's name as NumPy prints it, for messages.
    pub fn kind(&self) -> &'static str {
        match self.elements {
            Elements::Float(_) => "float",
            Elements::Int(_) => "int",
            Elements::Bool(_) => "bool",
        }
    }
}

/// Decodes the `.npy` file `bytes`, naming the array `key` in errors.
pub fn decode(key: &str, bytes: &[u8]) -> Result<Array> {
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err(bad(key, "not a .npy array (no \\x93NUMPY magic)"));
    }
    let (header_len, start) = match bytes[6] {
        1 => (usize::from(u16::from_le_bytes([bytes[8], bytes[9]])), 10),
        2 | 3 if bytes.len() >= 12 => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
        v => {
            return Err(bad(
                key,
                format!(".npy format version {v} is not supported"),
            ))
        }
    };
    let header = bytes
        .get(start..start + header_len)
        .ok_or_else(|| bad(key, ".npy header cut short"))?;
    let header = std::str::from_utf8(header).map_err(|_| bad(key, ".npy header is not text"))?;
    let descr =
        header_value(header, "descr").ok_or_else(|| bad(key, "no 'descr' in the .npy header"))?;
    let descr = descr.trim_matches(|c| c == '\'' || c == '"');
    if header_value(header, "fortran_order").map(str::trim) == Some("True") {
        return Err(bad(
            key,
            "stored in Fortran order; save it in C order (numpy.ascontiguousarray)",
        ));
    }
    let shape =
        parse_shape(header).ok_or_else(|| bad(key, "unreadable shape in the .npy header"))?;
    let count = shape
        .iter()
        .try_fold(1usize, |n, &d| n.checked_mul(d))
        .ok_or_else(|| bad(key, "shape too large"))?;
    let data = &bytes[start + header_len..];
    let elements = decode_elements(key, descr, count, data)?;
    Ok(Array { shape, elements })
}

/// The text after `'name':` in a header dict, up to the next top-level comma.
fn header_value<'a>(header: &'a str, name: &str) -> Option<&'a str> {
    let at = header.find(&format!("'{name}'"))? + name.len() + 2;
    let rest = header[at..].trim_start().strip_prefix(':')?.trim_start();
    let end = if rest.starts_with('(') {
        rest.find(')')? + 1
    } else {
        rest.find([',', '}']).unwrap_or(rest.len())
    };
    Some(&rest[..end])
}

/// The `'shape': (a, b, ...)` tuple.
fn parse_shape(header: &str) -> Option<Vec<usize>> {
    let tuple = header_value(header, "shape")?;
    let inner = tuple.strip_prefix('(')?.strip_suffix(')')?;
    inner
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.trim_end_matches('L').parse().ok())
        .collect()
}

fn decode_elements(key: &str, descr: &str, count: usize, data: &[u8]) -> Result<Elements> {
    let (order, code) = match descr.as_bytes().first() {
        Some(b'<' | b'|' | b'=') => ('<', &descr[1..]),
        Some(b'>') => ('>', &descr[1..]),
        _ => ('<', descr),
    };
    let size: usize = code
        .get(1..)
        .and_then(|s| s.parse().ok())
        .ok_or_else(|| bad(key, format!("dtype {descr:?} is not a number or bool type")))?;
    let kind = code.as_bytes()[0];
    let supported = matches!(
        (kind, size),
        (b'f', 2 | 4 | 8) | (b'b', 1) | (b'i' | b'u', 1 | 2 | 4 | 8)
    );
    if !supported {
        return Err(bad(
            key,
            format!("dtype {descr:?} is not a number or bool type"),
        ));
    }
    let needed = count
        .checked_mul(size)
        .ok_or_else(|| bad(key, "shape too large"))?;
    if data.len() != needed {
        return Err(bad(
            key,
            format!(
                "holds {} data bytes where its shape and dtype need {needed}",
                data.len()
            ),
        ));
    }
    let words = data.chunks_exact(size);
    let word = |w: &[u8]| -> [u8; 8] {
        let mut out = [0u8; 8];
        if order == '<' {
            out[..size].copy_from_slice(w);
        } else {
            for (o, b) in out[..size].iter_mut().zip(w.iter().rev()) {
                *o = *b;
            }
        }
        out
    };
    Ok(match (kind, size) {
        (b'f', 2) => Elements::Float(
            words
                .map(|w| half_to_f32(u16::from_le_bytes([word(w)[0], word(w)[1]])))
                .collect(),
        ),
        (b'f', 4) => Elements::Float(
            words
                .map(|w| f32::from_le_bytes(word(w)[..4].try_into().expect("4 bytes")))
                .collect(),
        ),
        (b'f', 8) => Elements::Float(words.map(|w| f64::from_le_bytes(word(w)) as f32).collect()),
        (b'b', 1) => Elements::Bool(words.map(|w| w[0] != 0).collect()),
        (b'i', 1 | 2 | 4 | 8) => Elements::Int(
            words
                .map(|w| {
                    // Sign-extend from the top byte of the word.
                    let shift = 64 - 8 * size as u32;
                    (i64::from_le_bytes(word(w)) << shift) >> shift
                })
                .collect(),
        ),
        (b'u', 1 | 2 | 4 | 8) => Elements::Int(
            words
                .map(|w| i64::try_from(u64::from_le_bytes(word(w))))
                .collect::<std::result::Result<_, _>>()
                .map_err(|_| bad(key, "an unsigned value above 2^63"))?,
        ),
        _ => {
            return Err(bad(
                key,
                format!("dtype {descr:?} is not a number or bool type"),
            ))
        }
    })
}

/// IEEE 754 half precision to f32.
fn half_to_f32(h: u16) -> f32 {
    let sign = if h & 0x8000 != 0 { -1.0 } else { 1.0 };
    let exponent = i32::from((h >> 10) & 0x1f);
    let fraction = f32::from(h & 0x3ff);
    sign * match exponent {
        0 => fraction * 2f32.powi(-24),
        31 if fraction == 0.0 => f32::INFINITY,
        31 => f32::NAN,
        e => (1.0 + fraction / 1024.0) * 2f32.powi(e - 15),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn npy(descr: &str, shape: &str, data: &[u8]) -> Vec<u8> {
        npy_ordered(descr, "False", shape, data)
    }

    fn npy_ordered(descr: &str, fortran: &str, shape: &str, data: &[u8]) -> Vec<u8> {
        let header =
            format!("{{'descr': '{descr}', 'fortran_order': {fortran}, 'shape': {shape}, }}\n");
        let mut out = b"\x93NUMPY\x01\x00".to_vec();
        out.extend_from_slice(&(header.len() as u16).to_le_bytes());
        out.extend_from_slice(header.as_bytes());
        out.extend_from_slice(data);
        out
    }

    #[test]
    fn every_supported_dtype_decodes_to_its_values() {
        let f8: Vec<u8> = [1.5f64, -2.0]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let a = decode("x", &npy("<f8", "(2,)", &f8)).unwrap();
        assert_eq!(a.elements, Elements::Float(vec![1.5, -2.0]));
        let be: Vec<u8> = [1.5f32, 3.0].iter().flat_map(|v| v.to_be_bytes()).collect();
        let a = decode("x", &npy(">f4", "(1, 2)", &be)).unwrap();
        assert_eq!(
            (a.shape.clone(), a.elements),
            (vec![1, 2], Elements::Float(vec![1.5, 3.0]))
        );
        let i2: Vec<u8> = [-3i16, 7].iter().flat_map(|v| v.to_le_bytes()).collect();
        assert_eq!(
            decode("x", &npy("<i2", "(2,)", &i2)).unwrap().elements,
            Elements::Int(vec![-3, 7])
        );
        assert_eq!(
            decode("x", &npy("|u1", "(2,)", &[255, 0]))
                .unwrap()
                .elements,
            Elements::Int(vec![255, 0])
        );
        assert_eq!(
            decode("x", &npy("|b1", "(3,)", &[1, 0, 1]))
                .unwrap()
                .elements,
            Elements::Bool(vec![true, false, true])
        );
        // 0x3c00 = 1.0, 0xc000 = -2.0 in half precision.
        assert_eq!(
            decode("x", &npy("<f2", "(2,)", &[0x00, 0x3c, 0x00, 0xc0]))
                .unwrap()
                .elements,
            Elements::Float(vec![1.0, -2.0])
        );
    }

    #[test]
    fn a_malformed_array_names_its_key_and_the_problem() {
        let message = |bytes: &[u8]| decode("rewards", bytes).unwrap_err().to_string();
        assert_eq!(
            message(b"PK\x03\x04 not npy"),
            "rewards: not a .npy array (no \\x93NUMPY magic)"
        );
        assert!(message(&npy("<U5", "(1,)", &[0; 20])).contains("not a number or bool type"));
        assert!(message(&npy("<f4", "(3,)", &[0; 8]))
            .contains("holds 8 data bytes where its shape and dtype need 12"));
        assert!(message(&npy_ordered("<f4", "True", "(1,)", &[0; 4])).contains("Fortran order"));
    }
}
