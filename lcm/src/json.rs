//! JSON form of the messages, for `wtw-go1 echo` / `send`: field names as in the `.lcm` types,
//! and the conventions of `shared/lcm/vectors.json` so echo output and fixtures compare directly:
//! NaN → "nan", +∞ → "inf", −∞ → "-inf", −0.0 → "-0.0"; f32 values widened exactly to f64;
//! integers exact (int64 never through f64).

use serde_json::Value;
use std::fmt;

/// Why a JSON value could not become a message.
#[derive(Clone, Debug, PartialEq)]
pub enum JsonError {
    NotAnObject,
    UnknownField(String),
    MissingField(&'static str),
    /// A value of the wrong kind, an array of the wrong length, or an integer out of range.
    BadValue {
        field: String,
        why: &'static str,
    },
}

impl JsonError {
    pub(crate) fn in_field(self, field: &str) -> JsonError {
        match self {
            JsonError::BadValue { why, .. } => JsonError::BadValue {
                field: field.to_string(),
                why,
            },
            other => other,
        }
    }
}

impl fmt::Display for JsonError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            JsonError::NotAnObject => write!(f, "expected a JSON object"),
            JsonError::UnknownField(k) => write!(f, "unknown field {k:?}"),
            JsonError::MissingField(k) => write!(f, "missing field {k:?}"),
            JsonError::BadValue { field, why } => write!(f, "field {field:?}: {why}"),
        }
    }
}

impl std::error::Error for JsonError {}

fn bad(why: &'static str) -> JsonError {
    JsonError::BadValue {
        field: String::new(),
        why,
    }
}

/// A message type with a JSON form.
pub trait JsonMessage: Sized {
    fn to_json(&self) -> Value;
    /// With `allow_missing`, absent fields keep their zero default (handy for `send`).
    fn from_json(value: &Value, allow_missing: bool) -> Result<Self, JsonError>;
}

pub trait ToJson {
    fn to_json(&self) -> Value;
}

pub trait FromJson: Sized {
    fn from_json(v: &Value) -> Result<Self, JsonError>;
}

/// A float in vectors.json's convention.
pub fn float_to_json(x: f64) -> Value {
    if x.is_nan() {
        Value::String("nan".into())
    } else if x == f64::INFINITY {
        Value::String("inf".into())
    } else if x == f64::NEG_INFINITY {
        Value::String("-inf".into())
    } else if x == 0.0 && x.is_sign_negative() {
        Value::String("-0.0".into())
    } else {
        // Finite, so from_f64 cannot fail; fall back to null rather than panic.
        serde_json::Number::from_f64(x)
            .map(Value::Number)
            .unwrap_or(Value::Null)
    }
}

/// Parses a float in vectors.json's convention (numbers, or the special strings).
pub fn float_from_json(v: &Value) -> Result<f64, JsonError> {
    match v {
        Value::Number(n) => n.as_f64().ok_or(bad("not a number")),
        Value::String(s) => match s.as_str() {
            "nan" => Ok(f64::NAN),
            "inf" => Ok(f64::INFINITY),
            "-inf" => Ok(f64::NEG_INFINITY),
            "-0.0" => Ok(-0.0),
            _ => Err(bad(
                "expected a number, \"nan\", \"inf\", \"-inf\" or \"-0.0\"",
            )),
        },
        _ => Err(bad("expected a number")),
    }
}

impl ToJson for f64 {
    fn to_json(&self) -> Value {
        float_to_json(*self)
    }
}
impl ToJson for f32 {
    fn to_json(&self) -> Value {
        float_to_json(f64::from(*self))
    }
}
impl FromJson for f64 {
    fn from_json(v: &Value) -> Result<Self, JsonError> {
        float_from_json(v)
    }
}
impl FromJson for f32 {
    fn from_json(v: &Value) -> Result<Self, JsonError> {
        // NaN: f64 quiet NaN narrows to the f32 quiet NaN 0x7fc00000, as vectors.json defines.
        float_from_json(v).map(|x| x as f32)
    }
}

macro_rules! json_int {
    ($($t:ty),*) => {$(
        impl ToJson for $t {
            fn to_json(&self) -> Value { Value::from(*self) }
        }
        impl FromJson for $t {
            fn from_json(v: &Value) -> Result<Self, JsonError> {
                let wide = v.as_i64().ok_or(bad("expected an integer"))?;
                <$t>::try_from(wide).map_err(|_| bad("integer out of range"))
            }
        }
    )*};
}
json_int!(i8, i16, i32, i64);

impl ToJson for u8 {
    fn to_json(&self) -> Value {
        Value::from(*self)
    }
}
impl FromJson for u8 {
    fn from_json(v: &Value) -> Result<Self, JsonError> {
        let wide = v.as_i64().ok_or(bad("expected an integer"))?;
        u8::try_from(wide).map_err(|_| bad("integer out of range"))
    }
}
impl ToJson for bool {
    fn to_json(&self) -> Value {
        Value::Bool(*self)
    }
}
impl FromJson for bool {
    fn from_json(v: &Value) -> Result<Self, JsonError> {
        v.as_bool().ok_or(bad("expected true or false"))
    }
}

impl<T: ToJson, const N: usize> ToJson for [T; N] {
    fn to_json(&self) -> Value {
        Value::Array(self.iter().map(ToJson::to_json).collect())
    }
}
impl<T: FromJson + Copy + Default, const N: usize> FromJson for [T; N] {
    fn from_json(v: &Value) -> Result<Self, JsonError> {
        let items = v.as_array().ok_or(bad("expected an array"))?;
        if items.len() != N {
            return Err(bad("array has the wrong length"));
        }
        let mut out = [T::default(); N];
        for (slot, item) in out.iter_mut().zip(items) {
            *slot = T::from_json(item)?;
        }
        Ok(out)
    }
}

use crate::messages::BridgeMessage;

/// The JSON object of any bridge message.
pub fn bridge_message_to_json(msg: &BridgeMessage) -> Value {
    match msg {
        BridgeMessage::LegControlData(m) => m.to_json(),
        BridgeMessage::StateEstimator(m) => m.to_json(),
        BridgeMessage::RcCommand(m) => m.to_json(),
        BridgeMessage::PdTauTargets(m) => m.to_json(),
    }
}

/// Builds a bridge message of type `ty` from JSON (missing fields allowed when `allow_missing`).
pub fn bridge_message_from_json(
    ty: crate::messages::BridgeType,
    v: &Value,
    allow_missing: bool,
) -> Result<BridgeMessage, JsonError> {
    use crate::messages::*;
    Ok(match ty {
        BridgeType::LegControlData => {
            BridgeMessage::LegControlData(LegControlData::from_json(v, allow_missing)?)
        }
        BridgeType::StateEstimator => {
            BridgeMessage::StateEstimator(StateEstimator::from_json(v, allow_missing)?)
        }
        BridgeType::RcCommand => BridgeMessage::RcCommand(RcCommand::from_json(v, allow_missing)?),
        BridgeType::PdTauTargets => {
            BridgeMessage::PdTauTargets(PdTauTargets::from_json(v, allow_missing)?)
        }
    })
}
