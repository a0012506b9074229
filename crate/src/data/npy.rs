//! Minimal NPY (NumPy format 1.0) reading and writing of little-endian float32 C-order
//! arrays, in memory. The format is a 10-byte preamble and a Python-dict header; the crates
//! that implement all of NPY (`npyz`, `ndarray-npy`) bring an array library this project
//! does not otherwise need, so the 60 lines live here, with round-trip tests.

use crate::error::NpyError;

/// Encodes `data` with `shape` as an NPY file (`<f4`, C order).
pub fn write_f32(shape: &[usize], data: &[f32]) -> Vec<u8> {
    assert_eq!(shape.iter().product::<usize>(), data.len(), "NPY shape does not match the data");
    let mut out = header_f32(shape);
    out.reserve(data.len() * 4);
    for v in data {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

/// The preamble and header of an NPY file of float32 with `shape` (`<f4`, C order): the
/// data, `shape.product()` little-endian floats, follows it (a writer that streams its data
/// writes this first).
pub fn header_f32(shape: &[usize]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(ToString::to_string).collect();
    let shape_txt = if dims.len() == 1 { format!("({},)", dims[0]) } else { format!("({})", dims.join(", ")) };
    let mut header = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {shape_txt}, }}");
    // Pad with spaces so that preamble + header + '\n' is a multiple of 64 bytes.
    let total = 10 + header.len() + 1;
    header.push_str(&" ".repeat(total.next_multiple_of(64) - total));
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len());
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out
}

/// Decodes an NPY file holding a little-endian float32 C-order array: (shape, data).
pub fn read_f32(bytes: &[u8]) -> Result<(Vec<usize>, Vec<f32>), NpyError> {
    let fmt = |d: &str| NpyError::Format { detail: d.to_string() };
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err(fmt("missing the \\x93NUMPY magic"));
    }
    let (hlen, start) = match bytes[6] {
        1 => (usize::from(u16::from_le_bytes([bytes[8], bytes[9]])), 10),
        2 | 3 if bytes.len() >= 12 => (u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize, 12),
        v => return Err(NpyError::Unsupported { detail: format!("format version {v}") }),
    };
    let header = bytes.get(start..start + hlen).ok_or_else(|| fmt("header runs past the end of the file"))?;
    let header = std::str::from_utf8(header).map_err(|_| fmt("header is not text"))?;
    if !header.contains("'descr': '<f4'") {
        return Err(NpyError::Unsupported { detail: format!("dtype in header {header:?}") });
    }
    if header.contains("'fortran_order': True") {
        return Err(NpyError::Unsupported { detail: "Fortran order".into() });
    }
    let s = header.find("'shape': (").ok_or_else(|| fmt("no shape in header"))? + 10;
    let e = s + header[s..].find(')').ok_or_else(|| fmt("unterminated shape"))?;
    let shape: Vec<usize> = header[s..e]
        .split(',')
        .map(str::trim)
        .filter(|t| !t.is_empty())
        .map(|t| t.parse().map_err(|_| fmt("shape is not a tuple of integers")))
        .collect::<Result<_, _>>()?;
    let n: usize = shape.iter().product();
    let body = &bytes[start + hlen..];
    if body.len() != n * 4 {
        return Err(fmt(&format!("data holds {} bytes, shape {shape:?} needs {}", body.len(), n * 4)));
    }
    let data = body.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
    Ok((shape, data))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_alignment() {
        for shape in [vec![8, 3, 64], vec![5], vec![0, 64], vec![2, 2, 2, 2]] {
            let n: usize = shape.iter().product();
            let data: Vec<f32> = (0..n).map(|i| i as f32 * 0.5 - 3.0).collect();
            let bytes = write_f32(&shape, &data);
            let hlen = usize::from(u16::from_le_bytes([bytes[8], bytes[9]]));
            assert_eq!((10 + hlen) % 64, 0);
            assert_eq!(read_f32(&bytes).unwrap(), (shape, data));
        }
    }

    #[test]
    fn rejects_other_files() {
        assert!(read_f32(b"RIFF....WAVE").is_err());
        let mut b = write_f32(&[4], &[1.0, 2.0, 3.0, 4.0]);
        b.truncate(b.len() - 1);
        assert!(read_f32(&b).is_err());
    }
}
