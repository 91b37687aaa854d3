//! Schema-driven CDR (XCDR1, as ROS 2 uses it) decoding into [`Value`]s and encoding back.
//!
//! Serialized messages start with the 4-byte encapsulation header (`00 01 00 00` little endian,
//! `00 00 00 00` big endian); alignment counts from the end of that header. Primitives align to
//! their size, strings are a u32 length that counts the terminating NUL, sequences a u32 count;
//! an empty sequence does not align for its (absent) elements. A type with no fields carries one
//! placeholder byte, as rosidl generates.

use std::sync::Arc;

use crate::error::{DecodeError, EncodeError};
use crate::schema::{BaseType, Cardinality, Field, MessageType, Primitive};
use crate::value::{Array, Message, Value};

const HEADER_LEN: usize = 4;

struct Failure {
    offset: usize,
    reason: String,
    /// Innermost first; reversed when reported.
    path: Vec<String>,
}

type Step<T> = Result<T, Failure>;

fn fail<T>(offset: usize, reason: impl Into<String>) -> Step<T> {
    Err(Failure {
        offset,
        reason: reason.into(),
        path: Vec::new(),
    })
}

trait InPath<T> {
    fn in_path(self, segment: impl FnOnce() -> String) -> Step<T>;
}

impl<T> InPath<T> for Step<T> {
    #[inline(always)]
    fn in_path(self, segment: impl FnOnce() -> String) -> Step<T> {
        self.map_err(|mut f| {
            f.path.push(segment());
            f
        })
    }
}

struct Reader<'a> {
    body: &'a [u8],
    pos: usize,
    little: bool,
}

macro_rules! read_num {
    ($self:ident, $t:ty) => {{
        const N: usize = std::mem::size_of::<$t>();
        $self.align(N);
        let bytes = $self.take(N)?;
        let array: [u8; N] = bytes.try_into().expect("took N bytes");
        if $self.little {
            <$t>::from_le_bytes(array)
        } else {
            <$t>::from_be_bytes(array)
        }
    }};
}

macro_rules! read_vec {
    ($self:ident, $t:ty, $n:expr) => {{
        const N: usize = std::mem::size_of::<$t>();
        let n = $n;
        if n > 0 {
            $self.align(N);
        }
        let total = n.checked_mul(N).unwrap_or(usize::MAX);
        let bytes = $self.take(total)?;
        let chunks = bytes.chunks_exact(N);
        if $self.little {
            chunks
                .map(|c| <$t>::from_le_bytes(c.try_into().expect("chunk of N")))
                .collect::<Vec<$t>>()
        } else {
            chunks
                .map(|c| <$t>::from_be_bytes(c.try_into().expect("chunk of N")))
                .collect::<Vec<$t>>()
        }
    }};
}

impl<'a> Reader<'a> {
    #[inline(always)]
    fn align(&mut self, n: usize) {
        self.pos = (self.pos + n - 1) & !(n - 1);
    }

    #[inline(always)]
    fn take(&mut self, n: usize) -> Step<&'a [u8]> {
        let left = self.body.len().saturating_sub(self.pos);
        if n > left {
            return fail(
                self.pos + HEADER_LEN,
                format!("message too short: needs {n} bytes, only {left} left"),
            );
        }
        let bytes = &self.body[self.pos..self.pos + n];
        self.pos += n;
        Ok(bytes)
    }

    fn count(&mut self, min_element_size: usize) -> Step<usize> {
        let at = self.pos;
        let n = read_num!(self, u32) as usize;
        let left = self.body.len().saturating_sub(self.pos);
        if n.saturating_mul(min_element_size) > left {
            return fail(
                at + HEADER_LEN,
                format!("sequence length {n} exceeds the {left} bytes left"),
            );
        }
        Ok(n)
    }

    fn string(&mut self) -> Step<String> {
        let at = self.pos;
        let len = self.count(1)?;
        if len == 0 {
            return Ok(String::new());
        }
        let bytes = self.take(len)?;
        let text = &bytes[..len - 1];
        match std::str::from_utf8(text) {
            Ok(s) => Ok(s.to_string()),
            Err(e) => fail(at + HEADER_LEN, format!("string is not UTF-8: {e}")),
        }
    }

    fn wstring(&mut self) -> Step<String> {
        let at = self.pos;
        let n = self.count(2)?;
        let units = read_vec!(self, u16, n);
        String::from_utf16(&units)
            .or_else(|e| fail(at + HEADER_LEN, format!("wstring is not UTF-16: {e}")))
    }

    fn single(&mut self, base: &BaseType) -> Step<Value> {
        Ok(match base {
            BaseType::Primitive(p) => match p {
                Primitive::Bool => Value::Bool(self.take(1)?[0] != 0),
                Primitive::Byte | Primitive::Char | Primitive::U8 => Value::U8(self.take(1)?[0]),
                Primitive::I8 => Value::I8(self.take(1)?[0] as i8),
                Primitive::I16 => Value::I16(read_num!(self, i16)),
                Primitive::U16 => Value::U16(read_num!(self, u16)),
                Primitive::I32 => Value::I32(read_num!(self, i32)),
                Primitive::U32 => Value::U32(read_num!(self, u32)),
                Primitive::I64 => Value::I64(read_num!(self, i64)),
                Primitive::U64 => Value::U64(read_num!(self, u64)),
                Primitive::F32 => Value::F32(read_num!(self, f32)),
                Primitive::F64 => Value::F64(read_num!(self, f64)),
            },
            BaseType::String { .. } => Value::String(self.string()?),
            BaseType::WString { .. } => Value::String(self.wstring()?),
            BaseType::Message(m) => Value::Message(self.message(m)?),
        })
    }

    fn array(&mut self, base: &BaseType, n: usize) -> Step<Array> {
        Ok(match base {
            BaseType::Primitive(p) => match p {
                Primitive::Bool => Array::Bool(self.take(n)?.iter().map(|b| *b != 0).collect()),
                Primitive::Byte | Primitive::Char | Primitive::U8 => {
                    Array::U8(self.take(n)?.to_vec())
                }
                Primitive::I8 => Array::I8(self.take(n)?.iter().map(|b| *b as i8).collect()),
                Primitive::I16 => Array::I16(read_vec!(self, i16, n)),
                Primitive::U16 => Array::U16(read_vec!(self, u16, n)),
                Primitive::I32 => Array::I32(read_vec!(self, i32, n)),
                Primitive::U32 => Array::U32(read_vec!(self, u32, n)),
                Primitive::I64 => Array::I64(read_vec!(self, i64, n)),
                Primitive::U64 => Array::U64(read_vec!(self, u64, n)),
                Primitive::F32 => Array::F32(read_vec!(self, f32, n)),
                Primitive::F64 => Array::F64(read_vec!(self, f64, n)),
            },
            BaseType::String { .. } => {
                let mut v = Vec::with_capacity(n);
                for i in 0..n {
                    v.push(self.string().in_path(|| format!("[{i}]"))?);
                }
                Array::String(v)
            }
            BaseType::WString { .. } => {
                let mut v = Vec::with_capacity(n);
                for i in 0..n {
                    v.push(self.wstring().in_path(|| format!("[{i}]"))?);
                }
                Array::String(v)
            }
            BaseType::Message(m) => {
                let mut v = Vec::with_capacity(n);
                for i in 0..n {
                    v.push(self.message(m).in_path(|| format!("[{i}]"))?);
                }
                Array::Message(v)
            }
        })
    }

    fn field(&mut self, field: &Field) -> Step<Value> {
        match field.cardinality {
            Cardinality::Single => self.single(&field.base),
            Cardinality::Fixed(n) => Ok(Value::Array(self.array(&field.base, n)?)),
            Cardinality::Sequence { .. } => {
                let n = self.count(min_size(&field.base))?;
                Ok(Value::Array(self.array(&field.base, n)?))
            }
        }
    }

    fn message(&mut self, ty: &Arc<MessageType>) -> Step<Message> {
        if ty.fields.is_empty() {
            self.take(1)?;
        }
        let mut fields = Vec::with_capacity(ty.fields.len());
        for f in &ty.fields {
            fields.push(self.field(f).in_path(|| f.name.clone())?);
        }
        Ok(Message {
            ty: ty.clone(),
            fields,
        })
    }
}

/// The fewest bytes one element can occupy, to reject absurd sequence counts before allocating.
fn min_size(base: &BaseType) -> usize {
    match base {
        BaseType::Primitive(p) => p.size(),
        BaseType::String { .. } | BaseType::WString { .. } => 4,
        BaseType::Message(_) => 1,
    }
}

fn join_path(mut path: Vec<String>) -> Vec<String> {
    path.reverse();
    // Array indices attach to the field before them: `position`, `[3]` -> `position[3]`.
    let mut out: Vec<String> = Vec::with_capacity(path.len());
    for segment in path {
        match out.last_mut() {
            Some(last) if segment.starts_with('[') => last.push_str(&segment),
            _ => out.push(segment),
        }
    }
    out
}

/// Decode a serialized message (with its encapsulation header) of type `ty`.
pub fn decode(ty: &Arc<MessageType>, data: &[u8]) -> Result<Message, DecodeError> {
    decode_with_rest(ty, data).map(|(m, _)| m)
}

/// Decode, also returning how many bytes after the message were left unread.
pub fn decode_with_rest(
    ty: &Arc<MessageType>,
    data: &[u8],
) -> Result<(Message, usize), DecodeError> {
    let error = |offset, reason: String, path| DecodeError {
        type_name: ty.name.clone(),
        path,
        offset,
        reason,
    };
    if data.len() < HEADER_LEN {
        return Err(error(
            0,
            format!(
                "message too short: {} bytes, no 4-byte encapsulation header",
                data.len()
            ),
            Vec::new(),
        ));
    }
    let little = match (data[0], data[1]) {
        (0, 0) => false,
        (0, 1) => true,
        (a, b) => {
            return Err(error(
                0,
                format!("unsupported CDR encapsulation {a:02x} {b:02x} (expected 00 00 or 00 01)"),
                Vec::new(),
            ))
        }
    };
    let mut reader = Reader {
        body: &data[HEADER_LEN..],
        pos: 0,
        little,
    };
    match reader.message(ty) {
        Ok(m) => Ok((m, reader.body.len().saturating_sub(reader.pos))),
        Err(f) => Err(error(f.offset, f.reason, join_path(f.path))),
    }
}

struct Writer {
    out: Vec<u8>,
    little: bool,
}

macro_rules! write_num {
    ($self:ident, $v:expr) => {{
        let v = $v;
        let size = std::mem::size_of_val(&v);
        $self.align(size);
        if $self.little {
            $self.out.extend_from_slice(&v.to_le_bytes());
        } else {
            $self.out.extend_from_slice(&v.to_be_bytes());
        }
    }};
}

type EncodeStep = Result<(), (Vec<String>, String)>;

fn mismatch(expected: &str, value: &Value) -> EncodeStep {
    Err((
        Vec::new(),
        format!("expected {expected}, got {}", value.kind()),
    ))
}

impl Writer {
    fn align(&mut self, n: usize) {
        let body = self.out.len() - HEADER_LEN;
        let padded = (body + n - 1) & !(n - 1);
        self.out.resize(HEADER_LEN + padded, 0);
    }

    fn count(&mut self, n: usize, bound: Option<usize>) -> EncodeStep {
        if let Some(b) = bound {
            if n > b {
                return Err((Vec::new(), format!("{n} elements exceed the bound {b}")));
            }
        }
        let n = u32::try_from(n)
            .map_err(|_| (Vec::new(), format!("{n} elements do not fit a u32 count")))?;
        write_num!(self, n);
        Ok(())
    }

    fn string(&mut self, s: &str, bound: Option<usize>) -> EncodeStep {
        if let Some(b) = bound {
            if s.len() > b {
                return Err((
                    Vec::new(),
                    format!("string of {} bytes exceeds the bound {b}", s.len()),
                ));
            }
        }
        self.count(s.len() + 1, None)?;
        self.out.extend_from_slice(s.as_bytes());
        self.out.push(0);
        Ok(())
    }

    fn wstring(&mut self, s: &str, bound: Option<usize>) -> EncodeStep {
        let units: Vec<u16> = s.encode_utf16().collect();
        if let Some(b) = bound {
            if units.len() > b {
                return Err((
                    Vec::new(),
                    format!("wstring of {} units exceeds the bound {b}", units.len()),
                ));
            }
        }
        self.count(units.len(), None)?;
        for u in units {
            write_num!(self, u);
        }
        Ok(())
    }

    fn single(&mut self, base: &BaseType, value: &Value) -> EncodeStep {
        match (base, value) {
            (BaseType::Primitive(p), v) => self.primitive(*p, v),
            (BaseType::String { bound }, Value::String(s)) => self.string(s, *bound),
            (BaseType::WString { bound }, Value::String(s)) => self.wstring(s, *bound),
            (BaseType::Message(m), Value::Message(msg)) => {
                if msg.ty.name != m.name {
                    return Err((
                        Vec::new(),
                        format!("expected {}, got {}", m.name, msg.ty.name),
                    ));
                }
                self.message(m, msg)
            }
            (BaseType::Message(m), v) => mismatch(&m.name, v),
            (_, v) => mismatch("a string", v),
        }
    }

    fn primitive(&mut self, p: Primitive, value: &Value) -> EncodeStep {
        match (p, value) {
            (Primitive::Bool, Value::Bool(b)) => self.out.push(u8::from(*b)),
            (Primitive::Byte | Primitive::Char | Primitive::U8, Value::U8(v)) => self.out.push(*v),
            (Primitive::I8, Value::I8(v)) => self.out.push(*v as u8),
            (Primitive::I16, Value::I16(v)) => write_num!(self, *v),
            (Primitive::U16, Value::U16(v)) => write_num!(self, *v),
            (Primitive::I32, Value::I32(v)) => write_num!(self, *v),
            (Primitive::U32, Value::U32(v)) => write_num!(self, *v),
            (Primitive::I64, Value::I64(v)) => write_num!(self, *v),
            (Primitive::U64, Value::U64(v)) => write_num!(self, *v),
            (Primitive::F32, Value::F32(v)) => write_num!(self, *v),
            (Primitive::F64, Value::F64(v)) => write_num!(self, *v),
            (p, v) => return mismatch(p.name(), v),
        }
        Ok(())
    }

    fn array(&mut self, base: &BaseType, array: &Array) -> EncodeStep {
        macro_rules! nums {
            ($v:expr, $($p:pat_param)|+) => {{
                match base {
                    BaseType::Primitive($($p)|+) => {}
                    _ => return Err((Vec::new(), format!("array elements do not fit {}", base_name(base)))),
                }
                if !$v.is_empty() {
                    let size = std::mem::size_of_val(&$v[0]);
                    self.align(size);
                }
                for x in $v.iter() {
                    if self.little {
                        self.out.extend_from_slice(&x.to_le_bytes());
                    } else {
                        self.out.extend_from_slice(&x.to_be_bytes());
                    }
                }
                Ok(())
            }};
        }
        match array {
            Array::Bool(v) => {
                if !matches!(base, BaseType::Primitive(Primitive::Bool)) {
                    return Err((
                        Vec::new(),
                        format!("bool array does not fit {}", base_name(base)),
                    ));
                }
                self.out.extend(v.iter().map(|b| u8::from(*b)));
                Ok(())
            }
            Array::U8(v) => nums!(v, Primitive::U8 | Primitive::Byte | Primitive::Char),
            Array::I8(v) => nums!(v, Primitive::I8),
            Array::I16(v) => nums!(v, Primitive::I16),
            Array::U16(v) => nums!(v, Primitive::U16),
            Array::I32(v) => nums!(v, Primitive::I32),
            Array::U32(v) => nums!(v, Primitive::U32),
            Array::I64(v) => nums!(v, Primitive::I64),
            Array::U64(v) => nums!(v, Primitive::U64),
            Array::F32(v) => nums!(v, Primitive::F32),
            Array::F64(v) => nums!(v, Primitive::F64),
            Array::String(v) => {
                for (i, s) in v.iter().enumerate() {
                    let step = match base {
                        BaseType::String { bound } => self.string(s, *bound),
                        BaseType::WString { bound } => self.wstring(s, *bound),
                        _ => {
                            return Err((
                                Vec::new(),
                                format!("string array does not fit {}", base_name(base)),
                            ))
                        }
                    };
                    step.map_err(|(mut p, r)| {
                        p.push(format!("[{i}]"));
                        (p, r)
                    })?;
                }
                Ok(())
            }
            Array::Message(v) => {
                for (i, m) in v.iter().enumerate() {
                    self.single(base, &Value::Message(m.clone()))
                        .map_err(|(mut p, r)| {
                            p.push(format!("[{i}]"));
                            (p, r)
                        })?;
                }
                Ok(())
            }
        }
    }

    fn field(&mut self, field: &Field, value: &Value) -> EncodeStep {
        match (field.cardinality, value) {
            (Cardinality::Single, v) => self.single(&field.base, v),
            (Cardinality::Fixed(n), Value::Array(a)) => {
                if a.len() != n {
                    return Err((
                        Vec::new(),
                        format!("fixed array needs {n} elements, got {}", a.len()),
                    ));
                }
                self.array(&field.base, a)
            }
            (Cardinality::Sequence { bound }, Value::Array(a)) => {
                self.count(a.len(), bound)?;
                self.array(&field.base, a)
            }
            (_, v) => mismatch("an array", v),
        }
    }

    fn message(&mut self, ty: &MessageType, msg: &Message) -> EncodeStep {
        if ty.fields.is_empty() {
            self.out.push(0);
        }
        if msg.fields.len() != ty.fields.len() {
            return Err((
                Vec::new(),
                format!(
                    "{} fields given, the type has {}",
                    msg.fields.len(),
                    ty.fields.len()
                ),
            ));
        }
        for (f, v) in ty.fields.iter().zip(&msg.fields) {
            self.field(f, v).map_err(|(mut p, r)| {
                p.push(f.name.clone());
                (p, r)
            })?;
        }
        Ok(())
    }
}

fn base_name(base: &BaseType) -> String {
    match base {
        BaseType::Primitive(p) => p.name().to_string(),
        BaseType::String { .. } => "string".to_string(),
        BaseType::WString { .. } => "wstring".to_string(),
        BaseType::Message(m) => m.name.clone(),
    }
}

/// Serialize a message as CDR with its encapsulation header (little endian unless `big_endian`).
pub fn encode(message: &Message, big_endian: bool) -> Result<Vec<u8>, EncodeError> {
    let mut writer = Writer {
        out: vec![0, u8::from(!big_endian), 0, 0],
        little: !big_endian,
    };
    writer
        .message(&message.ty, message)
        .map_err(|(path, reason)| EncodeError {
            type_name: message.ty.name.clone(),
            path: join_path(path).join("."),
            reason,
        })?;
    Ok(writer.out)
}
