//! Reader for safetensors files (the trainer's export format and the shared reference weights).
//!
//! Layout: u64 LE header length n, n bytes of JSON `{name: {dtype, shape, data_offsets: [s, e]}}`
//! (plus an optional `__metadata__`), then the data. Only F32 tensors are accepted. Every length
//! and offset is checked before it is used, and the header may not exceed the file.

use super::owned::{OwnedTensor, OwnedTensors};
use super::{Shape, WeightError};
use std::vec::Vec;

/// Upper bound on the JSON header (the format's own reference limit is 100 MB).
pub const MAX_HEADER: usize = 100 << 20;

pub fn read(bytes: &[u8]) -> Result<OwnedTensors, WeightError> {
    let len_bytes: [u8; 8] = bytes
        .get(..8)
        .ok_or(WeightError::Truncated)?
        .try_into()
        .map_err(|_| WeightError::Truncated)?;
    let n = u64::from_le_bytes(len_bytes);
    if n > MAX_HEADER as u64 || n > (bytes.len() - 8) as u64 {
        return Err(WeightError::Truncated);
    }
    let header = &bytes[8..8 + n as usize];
    let data = &bytes[8 + n as usize..];
    let json: serde_json::Value = serde_json::from_slice(header)
        .map_err(|_| WeightError::Format("safetensors: header is not valid JSON"))?;
    let map = json.as_object().ok_or(WeightError::Format(
        "safetensors: header is not a JSON object",
    ))?;
    let mut out = OwnedTensors::default();
    for (index, (name, info)) in map
        .iter()
        .filter(|(k, _)| k.as_str() != "__metadata__")
        .enumerate()
    {
        let bad = WeightError::BadTensor { index };
        if info.get("dtype").and_then(|d| d.as_str()) != Some("F32") {
            return Err(WeightError::UnsupportedDtype { index });
        }
        let dims: Vec<usize> = info
            .get("shape")
            .and_then(|s| s.as_array())
            .ok_or(bad)?
            .iter()
            .map(|d| d.as_u64().and_then(|d| usize::try_from(d).ok()).ok_or(bad))
            .collect::<Result<_, _>>()?;
        let shape = Shape::new(&dims).ok_or(bad)?;
        let numel = shape.numel().ok_or(bad)?;
        let offs = info
            .get("data_offsets")
            .and_then(|o| o.as_array())
            .ok_or(bad)?;
        let (start, end) = match offs.as_slice() {
            [s, e] => (s.as_u64().ok_or(bad)?, e.as_u64().ok_or(bad)?),
            _ => return Err(bad),
        };
        if start > end || end > data.len() as u64 || end - start != (numel as u64).saturating_mul(4)
        {
            return Err(bad);
        }
        let raw = &data[start as usize..end as usize];
        let values = raw
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        out.tensors.push(OwnedTensor {
            name: name.clone(),
            shape,
            data: values,
        });
    }
    out.sort_natural();
    Ok(out)
}

/// Writes tensors as a safetensors file (for the trainer's exports and round-trip tests).
pub fn write(tensors: &OwnedTensors) -> Vec<u8> {
    let mut header = serde_json::Map::new();
    let mut offset = 0usize;
    for t in &tensors.tensors {
        let end = offset + 4 * t.data.len();
        header.insert(
            t.name.clone(),
            serde_json::json!({"dtype": "F32", "shape": t.shape.as_slice(), "data_offsets": [offset, end]}),
        );
        offset = end;
    }
    let mut json = serde_json::to_vec(&serde_json::Value::Object(header)).unwrap_or_default();
    // Pad the header with spaces so the data starts 8-byte aligned, as the reference writer does.
    while !(8 + json.len()).is_multiple_of(8) {
        json.push(b' ');
    }
    let mut out = Vec::with_capacity(8 + json.len() + offset);
    out.extend_from_slice(&(json.len() as u64).to_le_bytes());
    out.extend_from_slice(&json);
    for t in &tensors.tensors {
        for v in &t.data {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out
}
