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

/// Read `n` numbers of type `$t` into the vector `$out` (cleared first, capacity reused).
macro_rules! read_vec_into {
    ($self:ident, $t:ty, $n:expr, $out:expr) => {{
        const N: usize = std::mem::size_of::<$t>();
        let n = $n;
        if n > 0 {
            $self.align(N);
        }
        let total = n.checked_mul(N).unwrap_or(usize::MAX);
        let bytes = $self.take(total)?;
        let out: &mut Vec<$t> = $out;
        out.clear();
        let chunks = bytes.chunks_exact(N);
        if $self.little {
            out.extend(chunks.map(|c| <$t>::from_le_bytes(c.try_into().expect("chunk of N"))));
        } else {
            out.extend(chunks.map(|c| <$t>::from_be_bytes(c.try_into().expect("chunk of N"))));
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

    fn string_into(&mut self, out: &mut String) -> Step<()> {
        let at = self.pos;
        let len = self.count(1)?;
        out.clear();
        if len == 0 {
            return Ok(());
        }
        let bytes = self.take(len)?;
        match std::str::from_utf8(&bytes[..len - 1]) {
            Ok(s) => {
                out.push_str(s);
                Ok(())
            }
            Err(e) => fail(at + HEADER_LEN, format!("string is not UTF-8: {e}")),
        }
    }

    fn wstring_into(&mut self, out: &mut String) -> Step<()> {
        let at = self.pos;
        let n = self.count(2)?;
        let mut units = Vec::new();
        read_vec_into!(self, u16, n, &mut units);
        out.clear();
        for ch in char::decode_utf16(units) {
            match ch {
                Ok(c) => out.push(c),
                Err(e) => return fail(at + HEADER_LEN, format!("wstring is not UTF-16: {e}")),
            }
        }
        Ok(())
    }

    fn text_into(&mut self, base: &BaseType, out: &mut String) -> Step<()> {
        match base {
            BaseType::WString { .. } => self.wstring_into(out),
            _ => self.string_into(out),
        }
    }

    /// Decode one element into `slot`, reusing its allocations when it already holds a value
    /// of the right shape.
    fn single_into(&mut self, base: &BaseType, slot: &mut Value) -> Step<()> {
        let value = match base {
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
            BaseType::String { .. } | BaseType::WString { .. } => {
                if !matches!(slot, Value::String(_)) {
                    *slot = Value::String(String::new());
                }
                let Value::String(s) = slot else {
                    unreachable!()
                };
                return self.text_into(base, s);
            }
            BaseType::Message(m) => {
                if !matches!(slot, Value::Message(_)) {
                    *slot = Value::Message(Message::unfilled(m));
                }
                let Value::Message(inner) = slot else {
                    unreachable!()
                };
                return self.message_into(m, inner);
            }
        };
        *slot = value;
        Ok(())
    }

    fn array_into(&mut self, base: &BaseType, n: usize, slot: &mut Value) -> Step<()> {
        let fits = match slot {
            Value::Array(a) => {
                std::mem::discriminant(a) == std::mem::discriminant(&Array::empty_for(base))
            }
            _ => false,
        };
        if !fits {
            *slot = Value::Array(Array::empty_for(base));
        }
        let Value::Array(array) = slot else {
            unreachable!()
        };
        match array {
            Array::Bool(v) => {
                let bytes = self.take(n)?;
                v.clear();
                v.extend(bytes.iter().map(|b| *b != 0));
            }
            Array::U8(v) => {
                let bytes = self.take(n)?;
                v.clear();
                v.extend_from_slice(bytes);
            }
            Array::I8(v) => {
                let bytes = self.take(n)?;
                v.clear();
                v.extend(bytes.iter().map(|b| *b as i8));
            }
            Array::I16(v) => read_vec_into!(self, i16, n, v),
            Array::U16(v) => read_vec_into!(self, u16, n, v),
            Array::I32(v) => read_vec_into!(self, i32, n, v),
            Array::U32(v) => read_vec_into!(self, u32, n, v),
            Array::I64(v) => read_vec_into!(self, i64, n, v),
            Array::U64(v) => read_vec_into!(self, u64, n, v),
            Array::F32(v) => read_vec_into!(self, f32, n, v),
            Array::F64(v) => read_vec_into!(self, f64, n, v),
            Array::String(v) => {
                v.truncate(n);
                for i in 0..n {
                    if i == v.len() {
                        v.push(String::new());
                    }
                    self.text_into(base, &mut v[i])
                        .in_path(|| format!("[{i}]"))?;
                }
            }
            Array::Message(v) => {
                let BaseType::Message(m) = base else {
                    unreachable!("array kind follows the base type")
                };
                v.truncate(n);
                for i in 0..n {
                    if i == v.len() {
                        v.push(Message::unfilled(m));
                    }
                    self.message_into(m, &mut v[i])
                        .in_path(|| format!("[{i}]"))?;
                }
            }
        }
        Ok(())
    }

    fn field_into(&mut self, field: &Field, slot: &mut Value) -> Step<()> {
        match field.cardinality {
            Cardinality::Single => self.single_into(&field.base, slot),
            Cardinality::Fixed(n) => self.array_into(&field.base, n, slot),
            Cardinality::Sequence { .. } => {
                let n = self.count(min_size(&field.base))?;
                self.array_into(&field.base, n, slot)
            }
        }
    }

    fn message_into(&mut self, ty: &Arc<MessageType>, msg: &mut Message) -> Step<()> {
        if !Arc::ptr_eq(&msg.ty, ty) {
            msg.ty = ty.clone();
            msg.fields.clear();
        }
        if ty.fields.is_empty() {
            self.take(1)?;
        }
        msg.fields.truncate(ty.fields.len());
        for (i, f) in ty.fields.iter().enumerate() {
            if i == msg.fields.len() {
                // A placeholder, replaced by a value of the field's shape.
                msg.fields.push(Value::Bool(false));
            }
            self.field_into(f, &mut msg.fields[i])
                .in_path(|| f.name.clone())?;
        }
        Ok(())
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
    let mut message = Message::unfilled(ty);
    let rest = decode_into(ty, data, &mut message)?;
    Ok((message, rest))
}

/// Decode into `message`, reusing its strings and vectors (the fast path for iterating many
/// messages of one type); returns the unread byte count. After an error `message` holds a
/// partly decoded value.
pub fn decode_into(
    ty: &Arc<MessageType>,
    data: &[u8],
    message: &mut Message,
) -> Result<usize, DecodeError> {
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
    match reader.message_into(ty, message) {
        Ok(()) => Ok(reader.body.len().saturating_sub(reader.pos)),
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
