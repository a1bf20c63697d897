//! The project's weight blob ("WTWB"): a small header, a tensor directory, then 64-byte aligned
//! little-endian data (f32, f16 or int8), protected by a CRC-32. Made to be embedded with
//! `include_bytes!` and read in place: parsing validates everything once and then hands out
//! `&[f32]` / `&[F16]` / `&[i8]` views.
//!
//! ```text
//! offset  size  field
//! 0       4     magic "WTWB"
//! 4       2     version (u16 LE) = 1
//! 6       2     tensor count n (u16 LE), at most MAX_TENSORS
//! 8       4     data offset (u32 LE, multiple of 64, ≥ 32 + 80·n)
//! 12      4     CRC-32 (IEEE) of bytes [0, 12) then [16, file length): everything else
//! 16      8     file length (u64 LE)
//! 24      8     reserved, zero
//! 32      80·n  tensor records:
//!                 0  name    40 bytes UTF-8, NUL-padded
//!                 40 dtype   u8 (0 = f32, 1 = f16 IEEE binary16, 2 = int8)
//!                 41 rank    u8 (1..=4)
//!                 42 —       2 bytes zero
//!                 44 dims    4 × u32 LE (unused ones zero)
//!                 60 offset  u64 LE, from the data offset, multiple of 64
//!                 68 nbytes  u64 LE = (4, 2 or 1) · Π dims
//!                 76 —       4 bytes zero
//! data          tensors in record order
//! ```
//! Tensors are listed in network order: per layer the weight [out, in] (row-major), then the bias.
//! An int8 weight is followed by its per-row scales (f32 [out], named `<weight>_scale` by
//! [`OwnedTensors::to_int8`](crate::weights::owned::OwnedTensors::to_int8)): row `j` stands for
//! `scale[j] · w[j, ..]`. Biases and scales are always f32. Version 1 readers that predate
//! dtypes 1 and 2 refuse such blobs with `UnsupportedDtype`, so the version stays 1.

use super::{
    crc32::Crc32, AnyTensorView, Shape, TensorData, TensorSource, TensorView, WeightError, MAX_RANK,
};
use crate::mlp::F16;

pub const MAGIC: [u8; 4] = *b"WTWB";
pub const VERSION: u16 = 1;
pub const HEADER_LEN: usize = 32;
pub const RECORD_LEN: usize = 80;
pub const NAME_LEN: usize = 40;
pub const ALIGN: usize = 64;
/// Directory capacity of the no_std reader.
pub const MAX_TENSORS: usize = 32;

/// A byte array with 64-byte alignment, for embedding a blob so it can be read in place:
/// `static BLOB: &Aligned<[u8]> = &Aligned(*include_bytes!("policy.wtwb"));`
#[repr(C, align(64))]
pub struct Aligned<T: ?Sized>(pub T);

#[derive(Clone, Copy, Debug)]
struct Record<'a> {
    name: &'a str,
    shape: Shape,
    data: TensorData<'a>,
}

/// A validated blob, borrowing its bytes.
#[derive(Clone, Debug)]
pub struct Blob<'a> {
    records: heapless::Vec<Record<'a>, MAX_TENSORS>,
}

fn u16_at(b: &[u8], at: usize) -> Result<u16, WeightError> {
    let s = b.get(at..at + 2).ok_or(WeightError::Truncated)?;
    Ok(u16::from_le_bytes([s[0], s[1]]))
}
fn u32_at(b: &[u8], at: usize) -> Result<u32, WeightError> {
    let s = b.get(at..at + 4).ok_or(WeightError::Truncated)?;
    let mut a = [0u8; 4];
    a.copy_from_slice(s);
    Ok(u32::from_le_bytes(a))
}
fn u64_at(b: &[u8], at: usize) -> Result<u64, WeightError> {
    let s = b.get(at..at + 8).ok_or(WeightError::Truncated)?;
    let mut a = [0u8; 8];
    a.copy_from_slice(s);
    Ok(u64::from_le_bytes(a))
}

/// Views little-endian f32 bytes in place. Fails unless aligned and a whole number of floats.
fn f32_view(bytes: &[u8]) -> Result<&[f32], WeightError> {
    if cfg!(target_endian = "big") {
        return Err(WeightError::BigEndianHost);
    }
    // SAFETY: every bit pattern is a valid f32, and `align_to` only yields the aligned middle.
    let (pre, mid, post) = unsafe { bytes.align_to::<f32>() };
    if !pre.is_empty() || !post.is_empty() {
        return Err(WeightError::Misaligned);
    }
    Ok(mid)
}

/// Views little-endian f16 bytes in place. Fails unless 2-byte aligned and whole.
fn f16_view(bytes: &[u8]) -> Result<&[F16], WeightError> {
    if cfg!(target_endian = "big") {
        return Err(WeightError::BigEndianHost);
    }
    // SAFETY: F16 is a transparent u16 (every bit pattern valid); `align_to` only yields the
    // aligned middle.
    let (pre, mid, post) = unsafe { bytes.align_to::<F16>() };
    if !pre.is_empty() || !post.is_empty() {
        return Err(WeightError::Misaligned);
    }
    Ok(mid)
}

fn i8_view(bytes: &[u8]) -> &[i8] {
    // SAFETY: i8 and u8 have the same size, alignment and validity (every bit pattern).
    unsafe { core::slice::from_raw_parts(bytes.as_ptr() as *const i8, bytes.len()) }
}

impl<'a> Blob<'a> {
    /// Validates `bytes` (lengths, magic, version, directory, alignment, CRC) and indexes it.
    pub fn parse(bytes: &'a [u8]) -> Result<Self, WeightError> {
        if bytes.len() < HEADER_LEN {
            return Err(WeightError::Truncated);
        }
        if bytes[0..4] != MAGIC {
            return Err(WeightError::BadMagic);
        }
        let version = u16_at(bytes, 4)?;
        if version != VERSION {
            return Err(WeightError::UnsupportedVersion(version));
        }
        let n = u16_at(bytes, 6)? as usize;
        if n > MAX_TENSORS {
            return Err(WeightError::TooManyTensors);
        }
        let data_offset = u32_at(bytes, 8)? as usize;
        let stored_crc = u32_at(bytes, 12)?;
        let file_len = u64_at(bytes, 16)?;
        if file_len != bytes.len() as u64 {
            return Err(WeightError::Truncated);
        }
        if !data_offset.is_multiple_of(ALIGN)
            || data_offset < HEADER_LEN + RECORD_LEN * n
            || data_offset > bytes.len()
        {
            return Err(WeightError::Format("blob: bad data offset"));
        }
        let computed = checksum(bytes);
        if computed != stored_crc {
            return Err(WeightError::Checksum {
                stored: stored_crc,
                computed,
            });
        }
        let data = &bytes[data_offset..];
        let mut records = heapless::Vec::new();
        for index in 0..n {
            let r = &bytes[HEADER_LEN + RECORD_LEN * index..HEADER_LEN + RECORD_LEN * (index + 1)];
            let bad = WeightError::BadTensor { index };
            let name_bytes = &r[..NAME_LEN];
            let name_len = name_bytes.iter().position(|&c| c == 0).unwrap_or(NAME_LEN);
            let name = core::str::from_utf8(&name_bytes[..name_len]).map_err(|_| bad)?;
            if name_bytes[name_len..].iter().any(|&c| c != 0) {
                return Err(bad);
            }
            let dtype = r[40];
            let elem: u64 = match dtype {
                0 => 4,
                1 => 2,
                2 => 1,
                _ => return Err(WeightError::UnsupportedDtype { index }),
            };
            let rank = r[41] as usize;
            if rank == 0 || rank > MAX_RANK {
                return Err(bad);
            }
            let mut dims = [0usize; MAX_RANK];
            for (k, d) in dims.iter_mut().enumerate() {
                *d = u32_at(r, 44 + 4 * k)? as usize;
                if k < rank && *d == 0 {
                    return Err(bad);
                }
            }
            if dims[rank..].iter().any(|&d| d != 0) {
                return Err(bad);
            }
            let shape = Shape { dims, rank };
            let offset = u64_at(r, 60)?;
            let nbytes = u64_at(r, 68)?;
            let numel = shape.numel().ok_or(bad)?;
            if nbytes != (numel as u64).saturating_mul(elem) || offset % ALIGN as u64 != 0 {
                return Err(bad);
            }
            let end = offset.checked_add(nbytes).ok_or(bad)?;
            if end > data.len() as u64 {
                return Err(bad);
            }
            let bytes = &data[offset as usize..end as usize];
            let tensor = match dtype {
                0 => TensorData::F32(f32_view(bytes)?),
                1 => TensorData::F16(f16_view(bytes)?),
                _ => TensorData::I8(i8_view(bytes)),
            };
            records
                .push(Record {
                    name,
                    shape,
                    data: tensor,
                })
                .map_err(|_| WeightError::TooManyTensors)?;
        }
        Ok(Blob { records })
    }
}

impl<'a> TensorSource<'a> for Blob<'a> {
    fn tensor_count(&self) -> usize {
        self.records.len()
    }
    fn tensor(&self, index: usize) -> Option<TensorView<'a>> {
        let r = self.records.get(index)?;
        match r.data {
            TensorData::F32(data) => Some(TensorView {
                name: r.name,
                shape: r.shape,
                data,
            }),
            _ => None,
        }
    }
    fn tensor_any(&self, index: usize) -> Option<AnyTensorView<'a>> {
        self.records.get(index).map(|r| AnyTensorView {
            name: r.name,
            shape: r.shape,
            data: r.data,
        })
    }
}

/// CRC-32 of the whole file except the checksum field itself (`bytes.len() ≥ 16`).
fn checksum(bytes: &[u8]) -> u32 {
    let mut crc = Crc32::new();
    crc.update(&bytes[..12]);
    crc.update(&bytes[16..]);
    crc.finish()
}

fn round_up(x: usize) -> usize {
    x.div_ceil(ALIGN) * ALIGN
}

/// Bytes needed to write `tensors` as a blob.
pub fn encoded_len(tensors: &dyn TensorSource<'_>) -> usize {
    let n = tensors.tensor_count();
    let mut len = round_up(HEADER_LEN + RECORD_LEN * n);
    for i in 0..n {
        if let Some(t) = tensors.tensor_any(i) {
            len = round_up(len + t.data.elem_size() * t.data.len());
        }
    }
    len
}

/// Writes `tensors` into `out` (exactly [`encoded_len`] bytes); returns the length written.
pub fn write(tensors: &dyn TensorSource<'_>, out: &mut [u8]) -> Result<usize, WeightError> {
    let n = tensors.tensor_count();
    if n > MAX_TENSORS {
        return Err(WeightError::TooManyTensors);
    }
    let len = encoded_len(tensors);
    let out = out.get_mut(..len).ok_or(WeightError::Truncated)?;
    out.fill(0);
    let data_offset = round_up(HEADER_LEN + RECORD_LEN * n);
    out[0..4].copy_from_slice(&MAGIC);
    out[4..6].copy_from_slice(&VERSION.to_le_bytes());
    out[6..8].copy_from_slice(&(n as u16).to_le_bytes());
    out[8..12].copy_from_slice(&(data_offset as u32).to_le_bytes());
    out[16..24].copy_from_slice(&(len as u64).to_le_bytes());
    let mut offset = 0usize;
    for index in 0..n {
        let t = tensors
            .tensor_any(index)
            .ok_or(WeightError::BadTensor { index })?;
        if t.name.len() > NAME_LEN || t.shape.rank == 0 || t.shape.numel() != Some(t.data.len()) {
            return Err(WeightError::BadTensor { index });
        }
        let r = &mut out[HEADER_LEN + RECORD_LEN * index..HEADER_LEN + RECORD_LEN * (index + 1)];
        r[..t.name.len()].copy_from_slice(t.name.as_bytes());
        r[40] = t.data.dtype_code();
        r[41] = t.shape.rank as u8;
        for (k, &d) in t.shape.as_slice().iter().enumerate() {
            let d = u32::try_from(d).map_err(|_| WeightError::BadTensor { index })?;
            r[44 + 4 * k..48 + 4 * k].copy_from_slice(&d.to_le_bytes());
        }
        r[60..68].copy_from_slice(&(offset as u64).to_le_bytes());
        let nbytes = t.data.elem_size() * t.data.len();
        r[68..76].copy_from_slice(&(nbytes as u64).to_le_bytes());
        let start = data_offset + offset;
        let dst = &mut out[start..start + nbytes];
        match t.data {
            TensorData::F32(d) => {
                for (chunk, v) in dst.chunks_exact_mut(4).zip(d) {
                    chunk.copy_from_slice(&v.to_le_bytes());
                }
            }
            TensorData::F16(d) => {
                for (chunk, v) in dst.chunks_exact_mut(2).zip(d) {
                    chunk.copy_from_slice(&v.0.to_le_bytes());
                }
            }
            TensorData::I8(d) => {
                for (b, v) in dst.iter_mut().zip(d) {
                    *b = *v as u8;
                }
            }
        }
        offset = round_up(offset + nbytes);
    }
    let c = checksum(out);
    out[12..16].copy_from_slice(&c.to_le_bytes());
    Ok(len)
}

/// Writes `tensors` as a blob into a new vector.
#[cfg(feature = "std")]
pub fn to_vec(tensors: &dyn TensorSource<'_>) -> Result<std::vec::Vec<u8>, WeightError> {
    let mut v = std::vec![0u8; encoded_len(tensors)];
    write(tensors, &mut v)?;
    Ok(v)
}
