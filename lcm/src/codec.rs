//! Big-endian LCM primitive encoding and the `lcm_message!` macro that turns one field list into
//! a Rust struct, its compile-time fingerprint and size, and a length- and fingerprint-checked
//! codec. `no_std`, no allocation, no panics: every byte access goes through `get`.

use core::fmt;

/// Why a buffer could not be decoded as a given message type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DecodeError {
    /// The buffer is not exactly the type's fixed encoded size. Checked first, so nothing is read
    /// from a short buffer; trailing bytes are rejected too (stricter than the reference decoders,
    /// which ignore them, because a length mismatch on these fixed-size types means a wrong type).
    WrongLength { expected: usize, actual: usize },
    /// The first 8 bytes are not this type's fingerprint.
    WrongFingerprint { expected: u64, found: u64 },
}

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DecodeError::WrongLength { expected, actual } => {
                write!(f, "wrong length: expected {expected} bytes, got {actual}")
            }
            DecodeError::WrongFingerprint { expected, found } => {
                write!(
                    f,
                    "wrong fingerprint: expected {expected:#018x}, found {found:#018x}"
                )
            }
        }
    }
}

/// Why a message could not be encoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EncodeError {
    /// The output buffer is shorter than the message's encoded size.
    BufferTooSmall { needed: usize, available: usize },
}

impl fmt::Display for EncodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EncodeError::BufferTooSmall { needed, available } => {
                write!(f, "buffer too small: need {needed} bytes, have {available}")
            }
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for DecodeError {}
#[cfg(feature = "std")]
impl std::error::Error for EncodeError {}

/// A cursor that writes into a caller's buffer and records overflow instead of panicking.
pub struct Writer<'a> {
    buf: &'a mut [u8],
    pos: usize,
    overflowed: bool,
}

impl<'a> Writer<'a> {
    pub fn new(buf: &'a mut [u8]) -> Self {
        Writer {
            buf,
            pos: 0,
            overflowed: false,
        }
    }

    pub fn put(&mut self, bytes: &[u8]) {
        let end = self.pos.saturating_add(bytes.len());
        match self.buf.get_mut(self.pos..end) {
            Some(dst) => {
                dst.copy_from_slice(bytes);
                self.pos = end;
            }
            None => self.overflowed = true,
        }
    }

    /// Bytes written so far, or `None` if any write did not fit.
    pub fn finish(self) -> Option<usize> {
        if self.overflowed {
            None
        } else {
            Some(self.pos)
        }
    }
}

/// A cursor over input bytes; a read past the end yields zeros and marks the reader as failed.
/// Decoders check the length before reading, so that path is never taken on accepted input, but
/// it keeps every read panic-free by construction.
pub struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
    failed: bool,
}

impl<'a> Reader<'a> {
    pub fn new(buf: &'a [u8]) -> Self {
        Reader {
            buf,
            pos: 0,
            failed: false,
        }
    }

    pub fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut out = [0u8; N];
        let end = self.pos.saturating_add(N);
        match self.buf.get(self.pos..end) {
            Some(src) => {
                out.copy_from_slice(src);
                self.pos = end;
            }
            None => self.failed = true,
        }
        out
    }

    pub fn failed(&self) -> bool {
        self.failed
    }
}

/// A value with a fixed big-endian LCM encoding.
pub trait WireField: Sized {
    /// Encoded size in bytes.
    const WIRE_SIZE: usize;
    fn put(&self, w: &mut Writer<'_>);
    fn take(r: &mut Reader<'_>) -> Self;
}

macro_rules! wire_number {
    ($($t:ty),*) => {$(
        impl WireField for $t {
            const WIRE_SIZE: usize = core::mem::size_of::<$t>();
            fn put(&self, w: &mut Writer<'_>) {
                w.put(&self.to_be_bytes());
            }
            fn take(r: &mut Reader<'_>) -> Self {
                <$t>::from_be_bytes(r.take::<{ core::mem::size_of::<$t>() }>())
            }
        }
    )*};
}
wire_number!(i8, u8, i16, i32, i64, f32, f64);

impl WireField for bool {
    const WIRE_SIZE: usize = 1;
    fn put(&self, w: &mut Writer<'_>) {
        w.put(&[*self as u8]);
    }
    fn take(r: &mut Reader<'_>) -> Self {
        r.take::<1>()[0] != 0
    }
}

impl<T: WireField + Copy + Default, const N: usize> WireField for [T; N] {
    const WIRE_SIZE: usize = T::WIRE_SIZE * N;
    fn put(&self, w: &mut Writer<'_>) {
        for x in self {
            x.put(w);
        }
    }
    fn take(r: &mut Reader<'_>) -> Self {
        let mut out = [T::default(); N];
        for x in out.iter_mut() {
            *x = T::take(r);
        }
        out
    }
}

/// Common interface of the generated message types, for code that is generic over them
/// (transport, logs, the CLI).
pub trait LcmMessage: Sized + Copy + Default {
    /// The `.lcm` struct name (no package: upstream has none).
    const TYPE_NAME: &'static str;
    /// The field list the fingerprint and size are computed from.
    const FIELDS: &'static [crate::fingerprint::FieldDef<'static>];
    /// lcm-gen's base hash of `FIELDS`.
    const BASE_HASH: u64;
    /// The 8 bytes every encoding starts with.
    const FINGERPRINT: u64;
    /// Exact encoded size, fingerprint included.
    const ENCODED_SIZE: usize;

    fn encode(&self, buf: &mut [u8]) -> Result<usize, EncodeError>;
    fn decode(buf: &[u8]) -> Result<Self, DecodeError>;
}

/// Checks length, then fingerprint, before any field is read.
pub fn check_header(buf: &[u8], expected_size: usize, expected_fp: u64) -> Result<(), DecodeError> {
    if buf.len() != expected_size {
        return Err(DecodeError::WrongLength {
            expected: expected_size,
            actual: buf.len(),
        });
    }
    let mut fp = [0u8; 8];
    if let Some(head) = buf.get(..8) {
        fp.copy_from_slice(head);
    }
    let found = u64::from_be_bytes(fp);
    if found != expected_fp {
        return Err(DecodeError::WrongFingerprint {
            expected: expected_fp,
            found,
        });
    }
    Ok(())
}

/// Maps an `.lcm` primitive name to its Rust type.
#[macro_export]
#[doc(hidden)]
macro_rules! lcm_rust_type {
    (int8_t) => {
        i8
    };
    (int16_t) => {
        i16
    };
    (int32_t) => {
        i32
    };
    (int64_t) => {
        i64
    };
    (float) => {
        f32
    };
    (double) => {
        f64
    };
    (byte) => {
        u8
    };
    (boolean) => {
        bool
    };
}

/// Maps an `.lcm` primitive name to its [`Primitive`](crate::fingerprint::Primitive).
#[macro_export]
#[doc(hidden)]
macro_rules! lcm_primitive {
    (int8_t) => {
        $crate::fingerprint::Primitive::Int8
    };
    (int16_t) => {
        $crate::fingerprint::Primitive::Int16
    };
    (int32_t) => {
        $crate::fingerprint::Primitive::Int32
    };
    (int64_t) => {
        $crate::fingerprint::Primitive::Int64
    };
    (float) => {
        $crate::fingerprint::Primitive::Float
    };
    (double) => {
        $crate::fingerprint::Primitive::Double
    };
    (byte) => {
        $crate::fingerprint::Primitive::Byte
    };
    (boolean) => {
        $crate::fingerprint::Primitive::Boolean
    };
}

/// The Rust type of a field: scalar, or a one-dimensional fixed array.
#[macro_export]
#[doc(hidden)]
macro_rules! lcm_field_type {
    ($ty:ident) => {
        $crate::lcm_rust_type!($ty)
    };
    ($ty:ident [$dim:literal]) => {
        [$crate::lcm_rust_type!($ty); $dim]
    };
}

/// Declares a flat LCM struct of primitive scalars and fixed one-dimensional arrays, written in
/// `.lcm` order and spelling. From that single list it derives the Rust struct (fields named as in
/// the `.lcm` file), `FIELDS`, the compile-time `BASE_HASH`/`FINGERPRINT`/`ENCODED_SIZE`, and
/// `encode`/`decode`. A compile-time assertion ties the Rust field types' sizes to the hashed list.
#[macro_export]
macro_rules! lcm_message {
    (
        $(#[$meta:meta])*
        pub struct $name:ident = $lcm_name:literal {
            $( $(#[$fmeta:meta])* $field:ident : $ty:ident $([$dim:literal])? ),* $(,)?
        }
    ) => {
        $(#[$meta])*
        #[allow(non_snake_case)]
        #[derive(Clone, Copy, Debug, Default, PartialEq)]
        pub struct $name {
            $( $(#[$fmeta])* pub $field: $crate::lcm_field_type!($ty $([$dim])?), )*
        }

        impl $name {
            /// The `.lcm` struct name.
            pub const TYPE_NAME: &'static str = $lcm_name;
            /// Field list in declaration order, as hashed by lcm-gen.
            pub const FIELDS: &'static [$crate::fingerprint::FieldDef<'static>] = &[
                $( $crate::fingerprint::FieldDef {
                    name: stringify!($field),
                    ty: $crate::lcm_primitive!($ty),
                    dims: &[$(stringify!($dim))?],
                }, )*
            ];
            /// lcm-gen base hash, computed at compile time.
            pub const BASE_HASH: u64 = $crate::fingerprint::base_hash(Self::FIELDS);
            /// On-wire fingerprint, computed at compile time.
            pub const FINGERPRINT: u64 = $crate::fingerprint::fingerprint(Self::FIELDS);
            /// Exact encoded size including the fingerprint.
            pub const ENCODED_SIZE: usize = {
                let from_schema = match $crate::fingerprint::encoded_size(Self::FIELDS) {
                    Some(n) => n,
                    None => panic!("non-constant dimension"),
                };
                let from_rust = 8 $( + <$crate::lcm_field_type!($ty $([$dim])?) as $crate::codec::WireField>::WIRE_SIZE )*;
                assert!(from_schema == from_rust, "Rust field types disagree with the LCM schema");
                from_schema
            };

            /// Encodes into `buf`, returning the number of bytes written (always `ENCODED_SIZE`).
            pub fn encode(&self, buf: &mut [u8]) -> Result<usize, $crate::codec::EncodeError> {
                use $crate::codec::WireField as _;
                if buf.len() < Self::ENCODED_SIZE {
                    return Err($crate::codec::EncodeError::BufferTooSmall {
                        needed: Self::ENCODED_SIZE,
                        available: buf.len(),
                    });
                }
                let mut w = $crate::codec::Writer::new(buf);
                w.put(&Self::FINGERPRINT.to_be_bytes());
                $( self.$field.put(&mut w); )*
                match w.finish() {
                    Some(n) => Ok(n),
                    None => Err($crate::codec::EncodeError::BufferTooSmall {
                        needed: Self::ENCODED_SIZE,
                        available: 0,
                    }),
                }
            }

            /// The encoding as a fixed array (no buffer-size error possible).
            pub fn to_bytes(&self) -> [u8; Self::ENCODED_SIZE] {
                let mut out = [0u8; Self::ENCODED_SIZE];
                // Cannot fail: the buffer is exactly ENCODED_SIZE.
                let _ = self.encode(&mut out);
                out
            }

            /// Decodes exactly `ENCODED_SIZE` bytes after checking length and fingerprint.
            pub fn decode(buf: &[u8]) -> Result<Self, $crate::codec::DecodeError> {
                use $crate::codec::WireField as _;
                $crate::codec::check_header(buf, Self::ENCODED_SIZE, Self::FINGERPRINT)?;
                let mut r = $crate::codec::Reader::new(buf.get(8..).unwrap_or(&[]));
                let msg = $name {
                    $( $field: <$crate::lcm_field_type!($ty $([$dim])?)>::take(&mut r), )*
                };
                if r.failed() {
                    return Err($crate::codec::DecodeError::WrongLength {
                        expected: Self::ENCODED_SIZE,
                        actual: buf.len(),
                    });
                }
                Ok(msg)
            }
        }

        impl $crate::codec::LcmMessage for $name {
            const TYPE_NAME: &'static str = $name::TYPE_NAME;
            const FIELDS: &'static [$crate::fingerprint::FieldDef<'static>] = $name::FIELDS;
            const BASE_HASH: u64 = $name::BASE_HASH;
            const FINGERPRINT: u64 = $name::FINGERPRINT;
            const ENCODED_SIZE: usize = $name::ENCODED_SIZE;
            fn encode(&self, buf: &mut [u8]) -> Result<usize, $crate::codec::EncodeError> {
                $name::encode(self, buf)
            }
            fn decode(buf: &[u8]) -> Result<Self, $crate::codec::DecodeError> {
                $name::decode(buf)
            }
        }

        #[cfg(feature = "std")]
        impl $crate::json::JsonMessage for $name {
            fn to_json(&self) -> serde_json::Value {
                let mut map = serde_json::Map::new();
                $( map.insert(stringify!($field).to_string(),
                              $crate::json::ToJson::to_json(&self.$field)); )*
                serde_json::Value::Object(map)
            }
            fn from_json(value: &serde_json::Value, allow_missing: bool)
                -> Result<Self, $crate::json::JsonError> {
                let obj = value.as_object().ok_or($crate::json::JsonError::NotAnObject)?;
                for key in obj.keys() {
                    if !Self::FIELDS.iter().any(|f| f.name == key) {
                        return Err($crate::json::JsonError::UnknownField(key.clone()));
                    }
                }
                let mut msg = Self::default();
                $(
                    match obj.get(stringify!($field)) {
                        Some(v) => msg.$field = $crate::json::FromJson::from_json(v)
                            .map_err(|e| e.in_field(stringify!($field)))?,
                        None if allow_missing => {}
                        None => return Err($crate::json::JsonError::MissingField(stringify!($field))),
                    }
                )*
                Ok(msg)
            }
        }
    };
}
