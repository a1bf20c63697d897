//! The lcm-gen fingerprint algorithm (`lcmgen/lcmgen.c`, `lcm-type-ref.md` § "Fingerprint
//! Computation"), as `const fn`s so every message type's fingerprint is computed at compile time
//! from the same field list the codec uses: a field added, renamed or resized cannot leave a
//! stale hand-copied constant behind.

/// LCM primitive types that the Go1 bridge messages (and the fixtures) use.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Primitive {
    Int8,
    Int16,
    Int32,
    Int64,
    Float,
    Double,
    Byte,
    Boolean,
}

impl Primitive {
    /// The type name exactly as written in `.lcm` files; it is part of the hash.
    pub const fn lcm_name(self) -> &'static str {
        match self {
            Primitive::Int8 => "int8_t",
            Primitive::Int16 => "int16_t",
            Primitive::Int32 => "int32_t",
            Primitive::Int64 => "int64_t",
            Primitive::Float => "float",
            Primitive::Double => "double",
            Primitive::Byte => "byte",
            Primitive::Boolean => "boolean",
        }
    }

    /// Encoded size of one element in bytes.
    pub const fn wire_size(self) -> usize {
        match self {
            Primitive::Int8 | Primitive::Byte | Primitive::Boolean => 1,
            Primitive::Int16 => 2,
            Primitive::Int32 | Primitive::Float => 4,
            Primitive::Int64 | Primitive::Double => 8,
        }
    }

    /// Parses an `.lcm` type name (used by tests that read the schema files).
    pub fn from_lcm_name(name: &str) -> Option<Primitive> {
        Some(match name {
            "int8_t" => Primitive::Int8,
            "int16_t" => Primitive::Int16,
            "int32_t" => Primitive::Int32,
            "int64_t" => Primitive::Int64,
            "float" => Primitive::Float,
            "double" => Primitive::Double,
            "byte" => Primitive::Byte,
            "boolean" => Primitive::Boolean,
            _ => return None,
        })
    }
}

/// One member of a flat LCM struct: a primitive scalar or a fixed-size (constant-dimension) array.
///
/// `dims` holds each dimension's size *text* as in the `.lcm` file ("12"), because lcm-gen hashes
/// the text, not the number.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FieldDef<'a> {
    pub name: &'a str,
    pub ty: Primitive,
    pub dims: &'a [&'a str],
}

/// Starting value of lcm-gen's hash.
const HASH_SEED: i64 = 0x1234_5678;

/// `hash_update(v, c) = ((v << 8) ^ (v >> 55)) + c` on signed 64-bit `v` (arithmetic shift) and
/// signed-char `c`, wrapping.
pub const fn hash_update(v: i64, c: i8) -> i64 {
    ((v << 8) ^ (v >> 55)).wrapping_add(c as i64)
}

/// `hash_string_update`: the length (as a signed char, like lcm-gen), then every byte.
pub const fn hash_string_update(mut v: i64, s: &str) -> i64 {
    let bytes = s.as_bytes();
    v = hash_update(v, bytes.len() as u8 as i8);
    let mut i = 0;
    while i < bytes.len() {
        v = hash_update(v, bytes[i] as i8);
        i += 1;
    }
    v
}

/// The base hash K of a struct with only primitive members (the struct name is not hashed).
pub const fn base_hash(fields: &[FieldDef<'_>]) -> u64 {
    let mut v = HASH_SEED;
    let mut f = 0;
    while f < fields.len() {
        let field = &fields[f];
        v = hash_string_update(v, field.name);
        v = hash_string_update(v, field.ty.lcm_name());
        v = hash_update(v, field.dims.len() as u8 as i8);
        let mut d = 0;
        while d < field.dims.len() {
            v = hash_update(v, 0); // mode 0: constant-size dimension
            v = hash_string_update(v, field.dims[d]);
            d += 1;
        }
        f += 1;
    }
    v as u64
}

/// The on-wire fingerprint: the base hash rotated left by one bit (one recursion level; no
/// member here is itself a struct).
pub const fn fingerprint(fields: &[FieldDef<'_>]) -> u64 {
    base_hash(fields).rotate_left(1)
}

/// Parses a decimal dimension text at compile time; `None` for anything but plain digits, which
/// would make the size a variable (member-named) dimension that these fixed-size codecs cannot hold.
pub const fn parse_dim(text: &str) -> Option<usize> {
    let bytes = text.as_bytes();
    if bytes.is_empty() {
        return None;
    }
    let mut value: usize = 0;
    let mut i = 0;
    while i < bytes.len() {
        let b = bytes[i];
        if b < b'0' || b > b'9' {
            return None;
        }
        value = match value.checked_mul(10) {
            Some(x) => match x.checked_add((b - b'0') as usize) {
                Some(y) => y,
                None => return None,
            },
            None => return None,
        };
        i += 1;
    }
    Some(value)
}

/// Encoded size of a message (fingerprint included); `None` if a dimension is not a constant.
pub const fn encoded_size(fields: &[FieldDef<'_>]) -> Option<usize> {
    let mut total = 8usize;
    let mut f = 0;
    while f < fields.len() {
        let mut count = 1usize;
        let mut d = 0;
        while d < fields[f].dims.len() {
            count = match parse_dim(fields[f].dims[d]) {
                Some(n) => count * n,
                None => return None,
            };
            d += 1;
        }
        total += count * fields[f].ty.wire_size();
        f += 1;
    }
    Some(total)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hash_update_treats_high_bytes_as_negative_chars() {
        // 0xff as a signed char is -1: the sum must go down, not up by 255.
        assert_eq!(hash_update(0, -1), -1);
        assert_eq!(hash_update(1, 0), 256);
        // The right shift is arithmetic: a negative v spreads its sign bit.
        assert_eq!(hash_update(i64::MIN, 0), (i64::MIN >> 55));
    }

    #[test]
    fn parse_dim_rejects_member_names_and_overflow() {
        assert_eq!(parse_dim("12"), Some(12));
        assert_eq!(parse_dim("n"), None);
        assert_eq!(parse_dim(""), None);
        assert_eq!(parse_dim("99999999999999999999999"), None);
    }

    #[test]
    fn blob_fixture_fingerprints_match_lcm_gen() {
        // udp_fragments.json: struct blob100k_t { byte data[100000]; } -> 0x2c215361f9aae96e
        let blob100k = [FieldDef {
            name: "data",
            ty: Primitive::Byte,
            dims: &["100000"],
        }];
        assert_eq!(fingerprint(&blob100k), 0x2c21_5361_f9aa_e96e);
        let blob140k = [FieldDef {
            name: "data",
            ty: Primitive::Byte,
            dims: &["140000"],
        }];
        assert_eq!(fingerprint(&blob140k), 0x2c21_5359_f9aa_e96e);
    }
}
