//! Dynamic message values, their JSON rendering, and building them from JSON.

use std::fmt::Write as _;
use std::sync::Arc;

use crate::error::EncodeError;
use crate::schema::{BaseType, Cardinality, Field, MessageType, Primitive};

/// One decoded field value. `byte` and `char` decode as `U8`; `wstring` as `String`.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    Bool(bool),
    I8(i8),
    U8(u8),
    I16(i16),
    U16(u16),
    I32(i32),
    U32(u32),
    I64(i64),
    U64(u64),
    F32(f32),
    F64(f64),
    String(String),
    Message(Message),
    Array(Array),
}

/// Arrays and sequences, stored unboxed per element type.
#[derive(Clone, Debug, PartialEq)]
pub enum Array {
    Bool(Vec<bool>),
    I8(Vec<i8>),
    U8(Vec<u8>),
    I16(Vec<i16>),
    U16(Vec<u16>),
    I32(Vec<i32>),
    U32(Vec<u32>),
    I64(Vec<i64>),
    U64(Vec<u64>),
    F32(Vec<f32>),
    F64(Vec<f64>),
    String(Vec<String>),
    Message(Vec<Message>),
}

/// A message instance: its type and one value per field, in definition order.
#[derive(Clone, Debug)]
pub struct Message {
    pub ty: Arc<MessageType>,
    pub fields: Vec<Value>,
}

impl PartialEq for Message {
    fn eq(&self, other: &Self) -> bool {
        self.ty.name == other.ty.name && self.fields == other.fields
    }
}

impl Array {
    pub fn len(&self) -> usize {
        match self {
            Self::Bool(v) => v.len(),
            Self::I8(v) => v.len(),
            Self::U8(v) => v.len(),
            Self::I16(v) => v.len(),
            Self::U16(v) => v.len(),
            Self::I32(v) => v.len(),
            Self::U32(v) => v.len(),
            Self::I64(v) => v.len(),
            Self::U64(v) => v.len(),
            Self::F32(v) => v.len(),
            Self::F64(v) => v.len(),
            Self::String(v) => v.len(),
            Self::Message(v) => v.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Element `index` as a value.
    pub fn get(&self, index: usize) -> Option<Value> {
        Some(match self {
            Self::Bool(v) => Value::Bool(*v.get(index)?),
            Self::I8(v) => Value::I8(*v.get(index)?),
            Self::U8(v) => Value::U8(*v.get(index)?),
            Self::I16(v) => Value::I16(*v.get(index)?),
            Self::U16(v) => Value::U16(*v.get(index)?),
            Self::I32(v) => Value::I32(*v.get(index)?),
            Self::U32(v) => Value::U32(*v.get(index)?),
            Self::I64(v) => Value::I64(*v.get(index)?),
            Self::U64(v) => Value::U64(*v.get(index)?),
            Self::F32(v) => Value::F32(*v.get(index)?),
            Self::F64(v) => Value::F64(*v.get(index)?),
            Self::String(v) => Value::String(v.get(index)?.clone()),
            Self::Message(v) => Value::Message(v.get(index)?.clone()),
        })
    }

    /// An empty array of the element type of `base`.
    pub fn empty_for(base: &BaseType) -> Self {
        match base {
            BaseType::Primitive(p) => match p {
                Primitive::Bool => Self::Bool(Vec::new()),
                Primitive::Byte | Primitive::Char | Primitive::U8 => Self::U8(Vec::new()),
                Primitive::I8 => Self::I8(Vec::new()),
                Primitive::I16 => Self::I16(Vec::new()),
                Primitive::U16 => Self::U16(Vec::new()),
                Primitive::I32 => Self::I32(Vec::new()),
                Primitive::U32 => Self::U32(Vec::new()),
                Primitive::I64 => Self::I64(Vec::new()),
                Primitive::U64 => Self::U64(Vec::new()),
                Primitive::F32 => Self::F32(Vec::new()),
                Primitive::F64 => Self::F64(Vec::new()),
            },
            BaseType::String { .. } | BaseType::WString { .. } => Self::String(Vec::new()),
            BaseType::Message(_) => Self::Message(Vec::new()),
        }
    }
}

impl Value {
    /// The value as f64 where it is a number or bool (u64/i64 beyond 2^53 lose precision).
    pub fn as_f64(&self) -> Option<f64> {
        Some(match self {
            Self::Bool(b) => f64::from(u8::from(*b)),
            Self::I8(v) => f64::from(*v),
            Self::U8(v) => f64::from(*v),
            Self::I16(v) => f64::from(*v),
            Self::U16(v) => f64::from(*v),
            Self::I32(v) => f64::from(*v),
            Self::U32(v) => f64::from(*v),
            Self::I64(v) => *v as f64,
            Self::U64(v) => *v as f64,
            Self::F32(v) => f64::from(*v),
            Self::F64(v) => *v,
            _ => return None,
        })
    }

    pub fn kind(&self) -> &'static str {
        match self {
            Self::Bool(_) => "bool",
            Self::I8(_) => "int8",
            Self::U8(_) => "uint8",
            Self::I16(_) => "int16",
            Self::U16(_) => "uint16",
            Self::I32(_) => "int32",
            Self::U32(_) => "uint32",
            Self::I64(_) => "int64",
            Self::U64(_) => "uint64",
            Self::F32(_) => "float32",
            Self::F64(_) => "float64",
            Self::String(_) => "string",
            Self::Message(_) => "message",
            Self::Array(_) => "array",
        }
    }

    /// Render as compact JSON (the `bag echo --json` format).
    pub fn to_json(&self) -> String {
        let mut out = String::new();
        write_value(&mut out, self);
        out
    }
}

impl Message {
    /// A message of type `ty` with every field at its default (the definition's default value
    /// where it has one, else zero, empty string, empty sequence, or fixed arrays of defaults).
    pub fn default_for(ty: &Arc<MessageType>) -> Self {
        let fields = ty.fields.iter().map(default_value).collect();
        Self {
            ty: ty.clone(),
            fields,
        }
    }

    /// A message of type `ty` with no field values yet: the starting point of
    /// [`decode_into`](crate::cdr::decode_into), which fills it.
    pub fn unfilled(ty: &Arc<MessageType>) -> Self {
        Self {
            ty: ty.clone(),
            fields: Vec::with_capacity(ty.fields.len()),
        }
    }

    /// The value of a field by name.
    pub fn get(&self, name: &str) -> Option<&Value> {
        self.ty.field_index(name).map(|i| &self.fields[i])
    }

    /// Set a field by name; the value is checked against the type when encoded.
    pub fn set(&mut self, name: &str, value: Value) -> Result<(), EncodeError> {
        let index = self.ty.field_index(name).ok_or_else(|| EncodeError {
            type_name: self.ty.name.clone(),
            path: name.to_string(),
            reason: "no such field".to_string(),
        })?;
        self.fields[index] = value;
        Ok(())
    }

    /// Render as compact JSON: fields in definition order.
    pub fn to_json(&self) -> String {
        let mut out = String::new();
        write_message(&mut out, self);
        out
    }

    /// Build a message of type `ty` from a JSON object in the `to_json` layout. Missing fields
    /// take their defaults; unknown fields and values of the wrong kind are errors.
    pub fn from_json(ty: &Arc<MessageType>, json: &serde_json::Value) -> Result<Self, EncodeError> {
        message_from_json(ty, json, "")
    }
}

fn default_value(field: &Field) -> Value {
    if field.cardinality == Cardinality::Single {
        return match &field.base {
            BaseType::Message(m) => Value::Message(Message::default_for(m)),
            base => field
                .default
                .as_deref()
                .and_then(|d| parse_default(base, d))
                .unwrap_or_else(|| zero_value(base)),
        };
    }
    if let Some(array) = field
        .default
        .as_deref()
        .and_then(|d| parse_array_default(&field.base, d))
    {
        return Value::Array(array);
    }
    let mut array = Array::empty_for(&field.base);
    if let Cardinality::Fixed(n) = field.cardinality {
        let element = zero_value(&field.base);
        for _ in 0..n {
            push_value(&mut array, element.clone()).expect("element matches its array");
        }
    }
    Value::Array(array)
}

/// An array default such as `[1, 2, 3]` or `["a", "b"]`.
fn parse_array_default(base: &BaseType, text: &str) -> Option<Array> {
    let items: Vec<serde_json::Value> = serde_json::from_str(text.trim()).ok()?;
    let mut array = Array::empty_for(base);
    for item in &items {
        push_value(&mut array, single_from_json(base, item, "").ok()?).ok()?;
    }
    Some(array)
}

fn zero_value(base: &BaseType) -> Value {
    match base {
        BaseType::Primitive(p) => match p {
            Primitive::Bool => Value::Bool(false),
            Primitive::Byte | Primitive::Char | Primitive::U8 => Value::U8(0),
            Primitive::I8 => Value::I8(0),
            Primitive::I16 => Value::I16(0),
            Primitive::U16 => Value::U16(0),
            Primitive::I32 => Value::I32(0),
            Primitive::U32 => Value::U32(0),
            Primitive::I64 => Value::I64(0),
            Primitive::U64 => Value::U64(0),
            Primitive::F32 => Value::F32(0.0),
            Primitive::F64 => Value::F64(0.0),
        },
        BaseType::String { .. } | BaseType::WString { .. } => Value::String(String::new()),
        BaseType::Message(m) => Value::Message(Message::default_for(m)),
    }
}

fn parse_default(base: &BaseType, text: &str) -> Option<Value> {
    let json = match base {
        BaseType::String { .. } | BaseType::WString { .. } => {
            let t = text.trim();
            let inner = if t.len() >= 2 && (t.starts_with('"') || t.starts_with('\'')) {
                &t[1..t.len() - 1]
            } else {
                t
            };
            return Some(Value::String(
                inner.replace("\\\"", "\"").replace("\\'", "'"),
            ));
        }
        BaseType::Primitive(Primitive::Bool) => match text.trim() {
            "true" | "True" | "1" => serde_json::Value::Bool(true),
            _ => serde_json::Value::Bool(false),
        },
        _ => serde_json::from_str(text.trim()).ok()?,
    };
    single_from_json(base, &json, "").ok()
}

pub(crate) fn push_value(array: &mut Array, value: Value) -> Result<(), String> {
    match (array, value) {
        (Array::Bool(a), Value::Bool(v)) => a.push(v),
        (Array::I8(a), Value::I8(v)) => a.push(v),
        (Array::U8(a), Value::U8(v)) => a.push(v),
        (Array::I16(a), Value::I16(v)) => a.push(v),
        (Array::U16(a), Value::U16(v)) => a.push(v),
        (Array::I32(a), Value::I32(v)) => a.push(v),
        (Array::U32(a), Value::U32(v)) => a.push(v),
        (Array::I64(a), Value::I64(v)) => a.push(v),
        (Array::U64(a), Value::U64(v)) => a.push(v),
        (Array::F32(a), Value::F32(v)) => a.push(v),
        (Array::F64(a), Value::F64(v)) => a.push(v),
        (Array::String(a), Value::String(v)) => a.push(v),
        (Array::Message(a), Value::Message(v)) => a.push(v),
        (_, v) => {
            return Err(format!(
                "element of kind {} does not fit the array",
                v.kind()
            ))
        }
    }
    Ok(())
}

fn json_error(ty: &str, path: &str, reason: String) -> EncodeError {
    EncodeError {
        type_name: ty.to_string(),
        path: path.to_string(),
        reason,
    }
}

fn message_from_json(
    ty: &Arc<MessageType>,
    json: &serde_json::Value,
    path: &str,
) -> Result<Message, EncodeError> {
    let object = json
        .as_object()
        .ok_or_else(|| json_error(&ty.name, path, format!("expected an object, got {json}")))?;
    let mut message = Message::default_for(ty);
    for (key, value) in object {
        let index = ty
            .field_index(key)
            .ok_or_else(|| json_error(&ty.name, &join(path, key), "no such field".to_string()))?;
        let field = &ty.fields[index];
        let field_path = join(path, key);
        message.fields[index] = match field.cardinality {
            Cardinality::Single => single_from_json(&field.base, value, &field_path)?,
            _ => {
                let items = value.as_array().ok_or_else(|| {
                    json_error(
                        &ty.name,
                        &field_path,
                        format!("expected an array, got {value}"),
                    )
                })?;
                let mut array = Array::empty_for(&field.base);
                for (i, item) in items.iter().enumerate() {
                    let element =
                        single_from_json(&field.base, item, &format!("{field_path}[{i}]"))?;
                    push_value(&mut array, element)
                        .map_err(|r| json_error(&ty.name, &field_path, r))?;
                }
                Value::Array(array)
            }
        };
    }
    Ok(message)
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

fn json_float(json: &serde_json::Value) -> Option<f64> {
    match json {
        serde_json::Value::Number(n) => n.as_f64(),
        serde_json::Value::String(s) => match s.as_str() {
            "NaN" => Some(f64::NAN),
            "Infinity" => Some(f64::INFINITY),
            "-Infinity" => Some(f64::NEG_INFINITY),
            _ => None,
        },
        _ => None,
    }
}

fn single_from_json(
    base: &BaseType,
    json: &serde_json::Value,
    path: &str,
) -> Result<Value, EncodeError> {
    let type_name = match base {
        BaseType::Message(m) => m.name.clone(),
        BaseType::Primitive(p) => p.name().to_string(),
        BaseType::String { .. } => "string".to_string(),
        BaseType::WString { .. } => "wstring".to_string(),
    };
    let bad = || json_error(&type_name, path, format!("value {json} does not fit"));
    macro_rules! int {
        ($variant:ident, $t:ty) => {{
            let v = json
                .as_i64()
                .and_then(|v| <$t>::try_from(v).ok())
                .or_else(|| json.as_u64().and_then(|v| <$t>::try_from(v).ok()))
                .ok_or_else(bad)?;
            Value::$variant(v)
        }};
    }
    Ok(match base {
        BaseType::Message(m) => Value::Message(message_from_json(m, json, path)?),
        BaseType::String { .. } | BaseType::WString { .. } => {
            Value::String(json.as_str().ok_or_else(bad)?.to_string())
        }
        BaseType::Primitive(p) => match p {
            Primitive::Bool => Value::Bool(json.as_bool().ok_or_else(bad)?),
            Primitive::Byte | Primitive::Char | Primitive::U8 => int!(U8, u8),
            Primitive::I8 => int!(I8, i8),
            Primitive::I16 => int!(I16, i16),
            Primitive::U16 => int!(U16, u16),
            Primitive::I32 => int!(I32, i32),
            Primitive::U32 => int!(U32, u32),
            Primitive::I64 => int!(I64, i64),
            Primitive::U64 => int!(U64, u64),
            Primitive::F32 => Value::F32(json_float(json).ok_or_else(bad)? as f32),
            Primitive::F64 => Value::F64(json_float(json).ok_or_else(bad)?),
        },
    })
}

pub(crate) fn write_json_string(out: &mut String, s: &str) {
    out.push('"');
    for ch in s.chars() {
        match ch {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            c if (c as u32) < 0x20 => {
                let _ = write!(out, "\\u{:04x}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
}

fn write_f64(out: &mut String, v: f64) {
    if v.is_nan() {
        out.push_str("\"NaN\"");
    } else if v.is_infinite() {
        out.push_str(if v > 0.0 {
            "\"Infinity\""
        } else {
            "\"-Infinity\""
        });
    } else {
        out.push_str(ryu::Buffer::new().format_finite(v));
    }
}

fn write_f32(out: &mut String, v: f32) {
    if v.is_nan() {
        out.push_str("\"NaN\"");
    } else if v.is_infinite() {
        out.push_str(if v > 0.0 {
            "\"Infinity\""
        } else {
            "\"-Infinity\""
        });
    } else {
        out.push_str(ryu::Buffer::new().format_finite(v));
    }
}

fn write_list<T>(out: &mut String, items: &[T], mut each: impl FnMut(&mut String, &T)) {
    out.push('[');
    for (i, item) in items.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        each(out, item);
    }
    out.push(']');
}

fn write_int(out: &mut String, v: impl std::fmt::Display) {
    let _ = write!(out, "{v}");
}

fn write_array(out: &mut String, array: &Array) {
    match array {
        Array::Bool(v) => write_list(out, v, |o, b| o.push_str(if *b { "true" } else { "false" })),
        Array::I8(v) => write_list(out, v, |o, x| write_int(o, x)),
        Array::U8(v) => write_list(out, v, |o, x| write_int(o, x)),
        Array::I16(v) => write_list(out, v, |o, x| write_int(o, x)),
        Array::U16(v) => write_list(out, v, |o, x| write_int(o, x)),
        Array::I32(v) => write_list(out, v, |o, x| write_int(o, x)),
        Array::U32(v) => write_list(out, v, |o, x| write_int(o, x)),
        Array::I64(v) => write_list(out, v, |o, x| write_int(o, x)),
        Array::U64(v) => write_list(out, v, |o, x| write_int(o, x)),
        Array::F32(v) => write_list(out, v, |o, x| write_f32(o, *x)),
        Array::F64(v) => write_list(out, v, |o, x| write_f64(o, *x)),
        Array::String(v) => write_list(out, v, |o, s| write_json_string(o, s)),
        Array::Message(v) => write_list(out, v, write_message),
    }
}

pub(crate) fn write_value(out: &mut String, value: &Value) {
    match value {
        Value::Bool(b) => out.push_str(if *b { "true" } else { "false" }),
        Value::I8(v) => write_int(out, v),
        Value::U8(v) => write_int(out, v),
        Value::I16(v) => write_int(out, v),
        Value::U16(v) => write_int(out, v),
        Value::I32(v) => write_int(out, v),
        Value::U32(v) => write_int(out, v),
        Value::I64(v) => write_int(out, v),
        Value::U64(v) => write_int(out, v),
        Value::F32(v) => write_f32(out, *v),
        Value::F64(v) => write_f64(out, *v),
        Value::String(s) => write_json_string(out, s),
        Value::Message(m) => write_message(out, m),
        Value::Array(a) => write_array(out, a),
    }
}

pub(crate) fn write_message(out: &mut String, message: &Message) {
    out.push('{');
    for (i, (field, value)) in message.ty.fields.iter().zip(&message.fields).enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        write_json_string(out, &field.name);
        out.push_str(": ");
        write_value(out, value);
    }
    out.push('}');
}
