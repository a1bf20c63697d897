//! Tensors copied into memory by the std readers, and the entry point that reads any
//! supported weights file.

use super::{
    blob, safetensors, torchscript, AnyTensorView, Shape, TensorData, TensorSource, TensorView,
    WeightError,
};
use crate::mlp::kernel::quantize_row_i8;
use crate::mlp::F16;
use std::string::String;
use std::vec::Vec;

/// One owned tensor.
#[derive(Clone, Debug, PartialEq)]
pub struct OwnedTensor {
    pub name: String,
    pub shape: Shape,
    pub data: Vec<f32>,
}

/// Tensors in network order, owned.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct OwnedTensors {
    pub tensors: Vec<OwnedTensor>,
}

/// Which file format a weights file is in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WeightFormat {
    Blob,
    Safetensors,
    TorchScript,
}

impl OwnedTensors {
    /// A [`TensorSource`] view for building networks.
    pub fn source(&self) -> OwnedSource<'_> {
        OwnedSource(self)
    }

    /// Guesses the format from the first bytes: "WTWB", a zip ("PK\3\4"), else safetensors.
    pub fn detect(bytes: &[u8]) -> WeightFormat {
        if bytes.starts_with(&blob::MAGIC) {
            WeightFormat::Blob
        } else if bytes.starts_with(b"PK\x03\x04") {
            WeightFormat::TorchScript
        } else {
            WeightFormat::Safetensors
        }
    }

    /// Reads weights in any supported format from memory.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, WeightError> {
        match Self::detect(bytes) {
            WeightFormat::Blob => Self::from_blob(bytes),
            WeightFormat::TorchScript => torchscript::read(bytes),
            WeightFormat::Safetensors => safetensors::read(bytes),
        }
    }

    /// Reads a weights file (blob, safetensors or TorchScript zip).
    pub fn from_file(path: &std::path::Path) -> Result<Self, std::string::String> {
        let bytes = std::fs::read(path).map_err(|e| std::format!("{}: {e}", path.display()))?;
        Self::from_bytes(&bytes).map_err(|e| std::format!("{}: {e}", path.display()))
    }

    /// Copies a blob (which may sit unaligned in a `Vec<u8>`) into owned tensors. A blob with
    /// f16 or int8 tensors is refused here ([`WeightError::UnsupportedDtype`]); read it with
    /// [`QuantizedTensors::from_blob`].
    pub fn from_blob(bytes: &[u8]) -> Result<Self, WeightError> {
        let q = QuantizedTensors::from_blob(bytes)?;
        let mut tensors = Vec::with_capacity(q.tensors.len());
        for (index, t) in q.tensors.into_iter().enumerate() {
            match t.data {
                OwnedData::F32(data) => tensors.push(OwnedTensor {
                    name: t.name,
                    shape: t.shape,
                    data,
                }),
                _ => return Err(WeightError::UnsupportedDtype { index }),
            }
        }
        Ok(OwnedTensors { tensors })
    }

    /// The same tensors with every weight matrix (rank 2) stored as f16 (round to nearest
    /// even); biases and other tensors stay f32.
    pub fn to_f16(&self) -> QuantizedTensors {
        let tensors = self
            .tensors
            .iter()
            .map(|t| QuantTensor {
                name: t.name.clone(),
                shape: t.shape,
                data: if t.shape.rank == 2 {
                    OwnedData::F16(t.data.iter().map(|&v| F16::from_f32(v)).collect())
                } else {
                    OwnedData::F32(t.data.clone())
                },
            })
            .collect();
        QuantizedTensors { tensors }
    }

    /// The same tensors with every weight matrix [rows, cols] stored as int8 with symmetric
    /// per-row scales (`scale = max|w_row|/127`), each followed by its scale tensor
    /// `<name>_scale` (f32, [rows]); biases and other tensors stay f32.
    pub fn to_int8(&self) -> QuantizedTensors {
        let mut tensors = Vec::with_capacity(2 * self.tensors.len());
        for t in &self.tensors {
            if t.shape.rank != 2 || t.shape.dims[1] == 0 {
                tensors.push(QuantTensor {
                    name: t.name.clone(),
                    shape: t.shape,
                    data: OwnedData::F32(t.data.clone()),
                });
                continue;
            }
            let (rows, cols) = (t.shape.dims[0], t.shape.dims[1]);
            let mut q = std::vec![0i8; t.data.len()];
            let mut scales = Vec::with_capacity(rows);
            for (row, qrow) in t.data.chunks_exact(cols).zip(q.chunks_exact_mut(cols)) {
                scales.push(quantize_row_i8(row, qrow));
            }
            tensors.push(QuantTensor {
                name: t.name.clone(),
                shape: t.shape,
                data: OwnedData::I8(q),
            });
            tensors.push(QuantTensor {
                name: std::format!("{}_scale", t.name),
                shape: Shape::new(&[rows]).unwrap_or_default(),
                data: OwnedData::F32(scales),
            });
        }
        QuantizedTensors { tensors }
    }

    /// The same tensors, all f32, as [`QuantizedTensors`] (to treat the three storage types alike).
    pub fn to_f32(&self) -> QuantizedTensors {
        QuantizedTensors::copy_from(&self.source())
    }

    /// Copies any tensor source.
    pub fn copy_from(src: &dyn TensorSource<'_>) -> Self {
        let tensors = (0..src.tensor_count())
            .filter_map(|i| src.tensor(i))
            .map(|t| OwnedTensor {
                name: t.name.into(),
                shape: t.shape,
                data: t.data.to_vec(),
            })
            .collect();
        OwnedTensors { tensors }
    }

    /// Writes these tensors as a blob.
    pub fn to_blob(&self) -> Result<Vec<u8>, WeightError> {
        blob::to_vec(&self.source())
    }

    /// The same tensors with `prefix` put before every name (e.g. to merge an adaptation
    /// module and a body into one blob as `adaptation.*` and `body.*`).
    pub fn prefixed(&self, prefix: &str) -> Self {
        let tensors = self
            .tensors
            .iter()
            .map(|t| OwnedTensor {
                name: std::format!("{prefix}{}", t.name),
                ..t.clone()
            })
            .collect();
        OwnedTensors { tensors }
    }

    /// Puts `tensor` in place of the one of the same name, or appends it: how a file's meta
    /// tensor (`meta.inference`, the training condition) is set, since its readers refuse one
    /// written twice.
    pub fn set(&mut self, tensor: OwnedTensor) {
        match self.tensors.iter_mut().find(|t| t.name == tensor.name) {
            Some(slot) => *slot = tensor,
            None => self.tensors.push(tensor),
        }
    }

    /// Appends another set of tensors.
    pub fn extend(&mut self, other: OwnedTensors) {
        self.tensors.extend(other.tensors);
    }

    /// Orders tensors as layers run: by the numbers in their dotted names (so `body.10` follows
    /// `body.2`), weight before bias. Safetensors headers carry no order of their own.
    pub fn sort_natural(&mut self) {
        self.tensors.sort_by_key(|a| natural_key(&a.name));
    }
}

/// Owned values of one tensor in their stored type.
#[derive(Clone, Debug, PartialEq)]
pub enum OwnedData {
    F32(Vec<f32>),
    F16(Vec<F16>),
    I8(Vec<i8>),
}

/// One owned tensor of any dtype.
#[derive(Clone, Debug, PartialEq)]
pub struct QuantTensor {
    pub name: String,
    pub shape: Shape,
    pub data: OwnedData,
}

/// Tensors in network order, owned, each f32, f16 or int8 (reduced-precision weights made at
/// load time with [`OwnedTensors::to_f16`] / [`OwnedTensors::to_int8`], or read from a blob).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct QuantizedTensors {
    pub tensors: Vec<QuantTensor>,
}

impl QuantizedTensors {
    /// A [`TensorSource`] view for building networks.
    pub fn source(&self) -> QuantizedSource<'_> {
        QuantizedSource(self)
    }

    /// Copies any tensor source, keeping dtypes.
    pub fn copy_from(src: &dyn TensorSource<'_>) -> Self {
        let tensors = (0..src.tensor_count())
            .filter_map(|i| src.tensor_any(i))
            .map(|t| QuantTensor {
                name: t.name.into(),
                shape: t.shape,
                data: match t.data {
                    TensorData::F32(d) => OwnedData::F32(d.to_vec()),
                    TensorData::F16(d) => OwnedData::F16(d.to_vec()),
                    TensorData::I8(d) => OwnedData::I8(d.to_vec()),
                },
            })
            .collect();
        QuantizedTensors { tensors }
    }

    /// Copies a blob of any dtypes (which may sit unaligned in a `Vec<u8>`).
    pub fn from_blob(bytes: &[u8]) -> Result<Self, WeightError> {
        // Vec<u8> gives no alignment promise: parse from an aligned copy.
        let mut words = std::vec![0u64; bytes.len().div_ceil(8)];
        let aligned: &mut [u8] = {
            // SAFETY: u64 → u8 reinterpretation of an owned buffer; lengths in bytes.
            let (_, mid, _) = unsafe { words.align_to_mut::<u8>() };
            mid
        };
        let aligned = &mut aligned[..bytes.len()];
        aligned.copy_from_slice(bytes);
        let parsed = blob::Blob::parse(aligned)?;
        Ok(Self::copy_from(&parsed))
    }

    /// Writes these tensors as a blob (dtype codes 0 = f32, 1 = f16, 2 = int8).
    pub fn to_blob(&self) -> Result<Vec<u8>, WeightError> {
        blob::to_vec(&self.source())
    }

    /// The same tensors with `prefix` put before every name.
    pub fn prefixed(&self, prefix: &str) -> Self {
        let tensors = self
            .tensors
            .iter()
            .map(|t| QuantTensor {
                name: std::format!("{prefix}{}", t.name),
                ..t.clone()
            })
            .collect();
        QuantizedTensors { tensors }
    }

    /// Appends another set of tensors.
    pub fn extend(&mut self, other: QuantizedTensors) {
        self.tensors.extend(other.tensors);
    }

    /// Bytes of tensor data (what a tick streams).
    pub fn data_bytes(&self) -> usize {
        self.tensors
            .iter()
            .map(|t| match &t.data {
                OwnedData::F32(d) => 4 * d.len(),
                OwnedData::F16(d) => 2 * d.len(),
                OwnedData::I8(d) => d.len(),
            })
            .sum()
    }
}

/// Borrowing view of [`QuantizedTensors`].
#[derive(Clone, Copy)]
pub struct QuantizedSource<'a>(&'a QuantizedTensors);

impl<'a> TensorSource<'a> for QuantizedSource<'a> {
    fn tensor_count(&self) -> usize {
        self.0.tensors.len()
    }
    fn tensor(&self, index: usize) -> Option<TensorView<'a>> {
        let t = self.0.tensors.get(index)?;
        match &t.data {
            OwnedData::F32(d) => Some(TensorView {
                name: &t.name,
                shape: t.shape,
                data: d,
            }),
            _ => None,
        }
    }
    fn tensor_any(&self, index: usize) -> Option<AnyTensorView<'a>> {
        self.0.tensors.get(index).map(|t| AnyTensorView {
            name: &t.name,
            shape: t.shape,
            data: match &t.data {
                OwnedData::F32(d) => TensorData::F32(d),
                OwnedData::F16(d) => TensorData::F16(d),
                OwnedData::I8(d) => TensorData::I8(d),
            },
        })
    }
}

/// Sort key: dotted components, numbers numerically, and `weight` before `bias`.
fn natural_key(name: &str) -> Vec<(u8, u64, String)> {
    name.split('.')
        .map(|part| match part.parse::<u64>() {
            Ok(n) => (0, n, String::new()),
            Err(_) => match part {
                "weight" => (1, 0, String::new()),
                "bias" => (1, 1, String::new()),
                _ => (2, 0, part.into()),
            },
        })
        .collect()
}

/// Borrowing view of [`OwnedTensors`].
#[derive(Clone, Copy)]
pub struct OwnedSource<'a>(&'a OwnedTensors);

impl<'a> TensorSource<'a> for OwnedSource<'a> {
    fn tensor_count(&self) -> usize {
        self.0.tensors.len()
    }
    fn tensor(&self, index: usize) -> Option<TensorView<'a>> {
        self.0.tensors.get(index).map(|t| TensorView {
            name: &t.name,
            shape: t.shape,
            data: &t.data,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn set_replaces_a_tensor_of_the_same_name_or_appends() {
        let mk = |n: &str, v: f32| OwnedTensor {
            name: n.into(),
            shape: Shape::default(),
            data: std::vec![v],
        };
        let mut t = OwnedTensors {
            tensors: std::vec![mk("a", 1.0), mk("meta.x", 2.0)],
        };
        t.set(mk("meta.x", 3.0));
        assert_eq!(t.tensors, std::vec![mk("a", 1.0), mk("meta.x", 3.0)]);
        t.set(mk("meta.y", 4.0));
        assert_eq!(t.tensors.len(), 3);
        assert_eq!(t.tensors[2], mk("meta.y", 4.0));
    }

    #[test]
    fn natural_order_puts_weight_first_and_numbers_numerically() {
        let mk = |n: &str| OwnedTensor {
            name: n.into(),
            shape: Shape::default(),
            data: Vec::new(),
        };
        let mut t = OwnedTensors {
            tensors: [
                "body.10.bias",
                "body.2.weight",
                "body.10.weight",
                "body.2.bias",
            ]
            .map(mk)
            .to_vec(),
        };
        t.sort_natural();
        let names: Vec<_> = t.tensors.iter().map(|t| t.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "body.2.weight",
                "body.2.bias",
                "body.10.weight",
                "body.10.bias"
            ]
        );
    }
}
