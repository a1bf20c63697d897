//! Weight sources: where a network's tensors come from, and the checks they pass first.
//!
//! Every format ends up as a [`TensorSource`]: an indexed list of named tensors with shapes, f32
//! ([`TensorSource::tensor`]) or, for reduced-precision weights, f16 / int8
//! ([`TensorSource::tensor_any`]).
//! Networks take tensors from it through a [`TensorCursor`], which checks each shape against the
//! network's compile-time sizes and rejects non-finite weights.
//!
//! - [`blob`]: the project's own firmware format, read zero-copy from `include_bytes!` (no_std).
//! - [`safetensors`] and [`torchscript`] (feature `std`): the trainer's and upstream's files,
//!   copied into an [`owned::OwnedTensors`] while loading.

pub mod blob;
pub mod crc32;
#[cfg(feature = "std")]
pub mod owned;
#[cfg(feature = "std")]
pub mod safetensors;
#[cfg(feature = "std")]
pub mod torchscript;

use core::fmt;

/// Most dimensions a tensor may have.
pub const MAX_RANK: usize = 4;

/// A tensor's shape: `rank` dimensions, the rest zero.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Shape {
    pub dims: [usize; MAX_RANK],
    pub rank: usize,
}

impl Shape {
    /// `None` when `dims` has more than [`MAX_RANK`] entries.
    pub fn new(dims: &[usize]) -> Option<Shape> {
        if dims.len() > MAX_RANK {
            return None;
        }
        let mut s = Shape {
            dims: [0; MAX_RANK],
            rank: dims.len(),
        };
        s.dims[..dims.len()].copy_from_slice(dims);
        Some(s)
    }

    pub fn as_slice(&self) -> &[usize] {
        &self.dims[..self.rank.min(MAX_RANK)]
    }

    /// Element count, `None` on overflow.
    pub fn numel(&self) -> Option<usize> {
        self.as_slice()
            .iter()
            .try_fold(1usize, |acc, &d| acc.checked_mul(d))
    }
}

impl fmt::Display for Shape {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "[")?;
        for (i, d) in self.as_slice().iter().enumerate() {
            if i > 0 {
                write!(f, ", ")?;
            }
            write!(f, "{d}")?;
        }
        write!(f, "]")
    }
}

/// Why weights were refused. Every reader returns one of these; none panics.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WeightError {
    /// The input ends before a structure it announces.
    Truncated,
    /// Wrong magic bytes: not a file of this format.
    BadMagic,
    UnsupportedVersion(u16),
    /// Tensor data is not 4-byte aligned in memory (embed the blob with [`blob::Aligned`]).
    Misaligned,
    /// Stored CRC-32 does not match the content.
    Checksum {
        stored: u32,
        computed: u32,
    },
    /// More tensors than a fixed-capacity reader holds.
    TooManyTensors,
    /// A tensor record is malformed (name, rank, offsets, size).
    BadTensor {
        index: usize,
    },
    /// A dtype the reader does not know, or not the one the network's storage type needs.
    UnsupportedDtype {
        index: usize,
    },
    /// The network needs another tensor and the source has none left.
    MissingTensor {
        expected: Shape,
    },
    /// A tensor's shape differs from the network's compile-time size.
    ShapeMismatch {
        index: usize,
        expected: Shape,
        found: Shape,
    },
    /// Tensors left over after the network was built (deeper network than the type).
    UnusedTensors {
        first: usize,
    },
    /// NaN or ±Inf among the weights.
    NonFinite {
        index: usize,
    },
    /// This reader needs a little-endian host.
    BigEndianHost,
    /// A std reader's structural error (JSON, zip, pickle), described in words.
    Format(&'static str),
}

impl fmt::Display for WeightError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            WeightError::Truncated => write!(f, "weights file truncated"),
            WeightError::BadMagic => write!(f, "not a weights file of this format (bad magic)"),
            WeightError::UnsupportedVersion(v) => write!(f, "unsupported format version {v}"),
            WeightError::Misaligned => write!(f, "tensor data not 4-byte aligned in memory"),
            WeightError::Checksum { stored, computed } => {
                write!(
                    f,
                    "checksum mismatch: stored {stored:#010x}, computed {computed:#010x}"
                )
            }
            WeightError::TooManyTensors => write!(f, "too many tensors"),
            WeightError::BadTensor { index } => write!(f, "tensor {index}: malformed record"),
            WeightError::UnsupportedDtype { index } => {
                write!(
                    f,
                    "tensor {index}: unsupported dtype or not the one the network stores"
                )
            }
            WeightError::MissingTensor { expected } => {
                write!(f, "missing a tensor of shape {expected}")
            }
            WeightError::ShapeMismatch {
                index,
                expected,
                found,
            } => {
                write!(f, "tensor {index}: shape {found}, network needs {expected}")
            }
            WeightError::UnusedTensors { first } => {
                write!(f, "tensor {first} and later are not used by the network")
            }
            WeightError::NonFinite { index } => write!(f, "tensor {index}: NaN or infinite weight"),
            WeightError::BigEndianHost => write!(f, "this reader needs a little-endian host"),
            WeightError::Format(m) => write!(f, "{m}"),
        }
    }
}

/// One tensor as a network sees it.
#[derive(Clone, Copy, Debug)]
pub struct TensorView<'a> {
    pub name: &'a str,
    pub shape: Shape,
    pub data: &'a [f32],
}

/// A tensor's values in their stored type.
#[derive(Clone, Copy, Debug)]
pub enum TensorData<'a> {
    F32(&'a [f32]),
    F16(&'a [crate::mlp::F16]),
    /// int8 weights; their per-row scales are the next tensor (f32, [rows]).
    I8(&'a [i8]),
}

impl TensorData<'_> {
    pub fn len(&self) -> usize {
        match self {
            TensorData::F32(d) => d.len(),
            TensorData::F16(d) => d.len(),
            TensorData::I8(d) => d.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Blob dtype code: 0 = f32, 1 = f16, 2 = int8.
    pub fn dtype_code(&self) -> u8 {
        match self {
            TensorData::F32(_) => 0,
            TensorData::F16(_) => 1,
            TensorData::I8(_) => 2,
        }
    }

    /// Bytes per element.
    pub fn elem_size(&self) -> usize {
        match self {
            TensorData::F32(_) => 4,
            TensorData::F16(_) => 2,
            TensorData::I8(_) => 1,
        }
    }
}

/// One tensor of any dtype.
#[derive(Clone, Copy, Debug)]
pub struct AnyTensorView<'a> {
    pub name: &'a str,
    pub shape: Shape,
    pub data: TensorData<'a>,
}

impl<'a> From<TensorView<'a>> for AnyTensorView<'a> {
    fn from(t: TensorView<'a>) -> Self {
        AnyTensorView {
            name: t.name,
            shape: t.shape,
            data: TensorData::F32(t.data),
        }
    }
}

/// An ordered list of tensors (layer by layer, weight before bias).
pub trait TensorSource<'a> {
    fn tensor_count(&self) -> usize;
    /// Tensor `index` if it is f32 (`None` past the end or for another dtype).
    fn tensor(&self, index: usize) -> Option<TensorView<'a>>;
    /// Tensor `index` in whatever dtype it is stored; sources of reduced-precision weights
    /// override this. Networks are loaded through it.
    fn tensor_any(&self, index: usize) -> Option<AnyTensorView<'a>> {
        self.tensor(index).map(Into::into)
    }
}

/// Fixed tensors given directly (e.g. `static` arrays in firmware), in network order.
pub struct SliceTensors<'a, const K: usize> {
    pub tensors: [TensorView<'a>; K],
}

impl<'a, const K: usize> TensorSource<'a> for SliceTensors<'a, K> {
    fn tensor_count(&self) -> usize {
        K
    }
    fn tensor(&self, index: usize) -> Option<TensorView<'a>> {
        self.tensors.get(index).copied()
    }
}

/// Walks a source's tensors whose names start with `prefix`, in order.
pub struct TensorCursor<'a, 's> {
    source: &'s dyn TensorSource<'a>,
    prefix: &'s str,
    next: usize,
}

impl<'a, 's> TensorCursor<'a, 's> {
    pub fn new(source: &'s dyn TensorSource<'a>, prefix: &'s str) -> Self {
        TensorCursor {
            source,
            prefix,
            next: 0,
        }
    }

    fn next_matching(&mut self) -> Option<(usize, AnyTensorView<'a>)> {
        while self.next < self.source.tensor_count() {
            let i = self.next;
            self.next += 1;
            if let Some(t) = self.source.tensor_any(i) {
                if t.name.starts_with(self.prefix) {
                    return Some((i, t));
                }
            }
        }
        None
    }

    /// The next tensor with shape `dims`, any dtype.
    fn take(&mut self, dims: &[usize]) -> Result<(usize, TensorData<'a>), WeightError> {
        let expected = Shape::new(dims).ok_or(WeightError::Format("tensor rank above 4"))?;
        let (index, t) = self
            .next_matching()
            .ok_or(WeightError::MissingTensor { expected })?;
        if t.shape != expected || t.data.len() != expected.numel().unwrap_or(usize::MAX) {
            return Err(WeightError::ShapeMismatch {
                index,
                expected,
                found: t.shape,
            });
        }
        Ok((index, t.data))
    }

    /// The next tensor, which must be f32, have shape `dims` and only finite values.
    pub fn take_f32(&mut self, dims: &[usize]) -> Result<&'a [f32], WeightError> {
        match self.take(dims)? {
            (index, TensorData::F32(d)) => {
                if d.iter().any(|v| !v.is_finite()) {
                    return Err(WeightError::NonFinite { index });
                }
                Ok(d)
            }
            (index, _) => Err(WeightError::UnsupportedDtype { index }),
        }
    }

    /// The next tensor, which must be f16, have shape `dims` and only finite values.
    pub fn take_f16(&mut self, dims: &[usize]) -> Result<&'a [crate::mlp::F16], WeightError> {
        match self.take(dims)? {
            (index, TensorData::F16(d)) => {
                if d.iter().any(|v| v.0 & 0x7c00 == 0x7c00) {
                    return Err(WeightError::NonFinite { index });
                }
                Ok(d)
            }
            (index, _) => Err(WeightError::UnsupportedDtype { index }),
        }
    }

    /// The next tensor, which must be int8 with shape `dims`.
    pub fn take_i8(&mut self, dims: &[usize]) -> Result<&'a [i8], WeightError> {
        match self.take(dims)? {
            (_, TensorData::I8(d)) => Ok(d),
            (index, _) => Err(WeightError::UnsupportedDtype { index }),
        }
    }

    /// Fails if tensors with the prefix remain: the file describes a bigger network.
    pub fn finish(mut self) -> Result<(), WeightError> {
        match self.next_matching() {
            Some((first, _)) => Err(WeightError::UnusedTensors { first }),
            None => Ok(()),
        }
    }
}

/// Why a policy file's meta scalar ([`meta_scalar`]) was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MetaError {
    /// Two tensors carry the name: which one counts would be a guess.
    Twice,
    /// Not one f32 of shape [1].
    NotOneF32,
    /// The source lists a tensor it cannot show (a dtype it does not read), so the name
    /// cannot be ruled out.
    Unreadable,
}

impl fmt::Display for MetaError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            MetaError::Twice => "appears twice",
            MetaError::NotOneF32 => "must be one f32 value (shape [1])",
            MetaError::Unreadable => {
                "cannot be ruled out: the file holds a tensor this reader cannot show"
            }
        })
    }
}

/// The value of the meta tensor `name` in a policy file (`meta.*`: one f32 beside the
/// networks, which the network loaders never read): `None` when there is none. The one reader
/// of every meta scalar, so each obeys the same rules: present once, shape [1], f32.
pub fn meta_scalar(source: &dyn TensorSource<'_>, name: &str) -> Result<Option<f32>, MetaError> {
    let mut found = None;
    for i in 0..source.tensor_count() {
        let t = source.tensor_any(i).ok_or(MetaError::Unreadable)?;
        if t.name != name {
            continue;
        }
        if found.is_some() {
            return Err(MetaError::Twice);
        }
        found = Some(match (t.shape.as_slice(), t.data) {
            ([1], TensorData::F32([v])) => *v,
            _ => return Err(MetaError::NotOneF32),
        });
    }
    Ok(found)
}

/// Every meta tensor a policy file may carry: the training condition the trainer writes
/// (`sim-harness`: action delay, actuator model) and how the file is run
/// ([`crate::symmetry::META_INFERENCE`]).
pub const KNOWN_META: [&str; 3] = [
    "meta.train_action_delay_s",
    "meta.train_actuator",
    crate::symmetry::META_INFERENCE,
];

/// The first `meta.*` tensor of `source` that no reader knows ([`KNOWN_META`]), if any: a
/// misspelt mark (`meta.inferences`) would otherwise be ignored without a word, so loaders warn.
pub fn unknown_meta<'a>(source: &dyn TensorSource<'a>) -> Option<&'a str> {
    (0..source.tensor_count())
        .filter_map(|i| source.tensor_any(i))
        .map(|t| t.name)
        .find(|name| name.starts_with("meta.") && !KNOWN_META.contains(name))
}

/// The name prefix to load one module with: `want` (e.g. `"body."`) if any tensor of `source`
/// carries it — a merged file holding several modules — else `""` (a file of one module whose
/// names have no prefix, such as upstream `.jit` files).
pub fn module_prefix(source: &dyn TensorSource<'_>, want: &'static str) -> &'static str {
    let carries = (0..source.tensor_count())
        .any(|i| source.tensor(i).is_some_and(|t| t.name.starts_with(want)));
    if carries {
        want
    } else {
        ""
    }
}

/// Builds network `N` from the tensors of `source` whose names start with `prefix`
/// (e.g. `"adaptation."`, `"body."`, or `""` for all), checking every shape and that no
/// tensor is left over.
pub fn load_network<'a, N: crate::mlp::Load<'a>>(
    source: &dyn TensorSource<'a>,
    prefix: &str,
    hidden: crate::mlp::Activation,
    kernel: crate::mlp::Kernel,
) -> Result<N, WeightError> {
    let mut cursor = TensorCursor::new(source, prefix);
    let net = N::load(&mut cursor, hidden, kernel)?;
    cursor.finish()?;
    Ok(net)
}
