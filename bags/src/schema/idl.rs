//! The OMG IDL subset that rosidl generates (`rosidl_adapter`'s `.idl` files, and the `ros2idl`
//! definitions rosbag2 stores for types that only have an `.idl`): nested `module`s, `struct`s,
//! `typedef`s of fixed arrays and scoped names, `sequence<T>` / `sequence<T, N>`, `string`,
//! `string<N>`, `wstring`, the primitive types, `const`s (in `<Name>_Constants` modules, as
//! rosidl writes a message's constants), `@default (value=...)` annotations, comments and
//! `#include` lines. Other annotations (`@verbatim`, `@key`, `@unit`, ...) are skipped; `enum`,
//! `union`, `wchar`, `long double` and multi-dimensional arrays, which ROS 2 interfaces do not
//! have, are errors.

use std::collections::BTreeMap;

use super::{
    quote_string, service_event, BaseType, Cardinality, Constant, ParsedType, Primitive,
    UnresolvedBase, UnresolvedField,
};
use crate::error::SchemaError;

#[derive(Clone, Debug, PartialEq)]
enum Tok {
    Ident(String),
    Number(String),
    Str(String),
    Char(String),
    Punct(&'static str),
}

#[derive(Clone, Debug)]
struct Token {
    tok: Tok,
    line: usize,
}

fn tokenize(text: &str, first_line: usize, context: &str) -> Result<Vec<Token>, SchemaError> {
    let bytes = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    let mut line = first_line;
    let mut line_start = true;
    let err = |line: usize, reason: &str| {
        let shown = text
            .lines()
            .nth(line - first_line)
            .unwrap_or("")
            .to_string();
        SchemaError::new(context, line, &shown, reason)
    };
    while i < bytes.len() {
        let c = bytes[i];
        if c == b'\n' {
            line += 1;
            line_start = true;
            i += 1;
            continue;
        }
        if c.is_ascii_whitespace() {
            i += 1;
            continue;
        }
        if line_start && c == b'#' {
            // A preprocessor line (#include, #pragma): nothing to parse.
            while i < bytes.len() && bytes[i] != b'\n' {
                i += 1;
            }
            continue;
        }
        line_start = false;
        if text[i..].starts_with("//") {
            while i < bytes.len() && bytes[i] != b'\n' {
                i += 1;
            }
            continue;
        }
        if text[i..].starts_with("/*") {
            let end = text[i + 2..]
                .find("*/")
                .ok_or_else(|| err(line, "unterminated /* comment"))?;
            line += text[i..i + 2 + end].matches('\n').count();
            i += end + 4;
            continue;
        }
        if c.is_ascii_alphabetic() || c == b'_' {
            let start = i;
            while i < bytes.len() && (bytes[i].is_ascii_alphanumeric() || bytes[i] == b'_') {
                i += 1;
            }
            out.push(Token {
                tok: Tok::Ident(text[start..i].to_string()),
                line,
            });
            continue;
        }
        if c.is_ascii_digit() || (c == b'.' && bytes.get(i + 1).is_some_and(u8::is_ascii_digit)) {
            let start = i;
            while i < bytes.len()
                && (bytes[i].is_ascii_alphanumeric()
                    || bytes[i] == b'.'
                    || ((bytes[i] == b'+' || bytes[i] == b'-')
                        && matches!(bytes[i - 1], b'e' | b'E')
                        && !text[start..i].starts_with("0x")))
            {
                i += 1;
            }
            out.push(Token {
                tok: Tok::Number(text[start..i].to_string()),
                line,
            });
            continue;
        }
        if c == b'"' || c == b'\'' {
            let (value, len) = string_literal(&text[i..]).map_err(|r| err(line, &r))?;
            line += text[i..i + len].matches('\n').count();
            i += len;
            out.push(Token {
                tok: if c == b'"' {
                    Tok::Str(value)
                } else {
                    Tok::Char(value)
                },
                line,
            });
            continue;
        }
        let punct = [
            "::", ":", "{", "}", ";", "<", ">", ",", "[", "]", "(", ")", "=", "@", "-", "+",
        ]
        .into_iter()
        .find(|p| text[i..].starts_with(p))
        .ok_or_else(|| err(line, &format!("unexpected character `{}`", c as char)))?;
        out.push(Token {
            tok: Tok::Punct(punct),
            line,
        });
        i += punct.len();
    }
    Ok(out)
}

/// An IDL string literal at the start of `text`: its value and its length in bytes.
fn string_literal(text: &str) -> Result<(String, usize), String> {
    let quote = text.chars().next().expect("a quote");
    let mut out = String::new();
    let mut chars = text.char_indices().skip(1);
    while let Some((i, ch)) = chars.next() {
        if ch == quote {
            return Ok((out, i + 1));
        }
        if ch != '\\' {
            out.push(ch);
            continue;
        }
        let (_, escaped) = chars.next().ok_or("unterminated string")?;
        out.push(match escaped {
            'n' => '\n',
            't' => '\t',
            'r' => '\r',
            '0' => '\0',
            other => other,
        });
    }
    Err("unterminated string".to_string())
}

/// A type as written in IDL, before typedefs are expanded.
#[derive(Clone, Debug)]
enum IdlType {
    Primitive(Primitive),
    String(Option<usize>),
    WString(Option<usize>),
    /// A scoped name (`a::b::C` or `C`), as written.
    Named(String),
    Sequence(Box<IdlType>, Option<usize>),
    Array(Box<IdlType>, usize),
}

struct Parser<'a> {
    tokens: Vec<Token>,
    pos: usize,
    context: &'a str,
    text: &'a str,
    first_line: usize,
    /// Module path -> typedef name -> type.
    typedefs: BTreeMap<String, IdlType>,
    structs: Vec<StructDef>,
    /// Module path (`a::b::Name_Constants`) -> constants.
    constants: BTreeMap<String, Vec<Constant>>,
    /// Nesting of modules and sequences being parsed (bounded: the input is untrusted).
    depth: usize,
}

/// Deepest nesting of modules or of sequence types accepted.
const MAX_DEPTH: usize = 64;

struct StructDef {
    /// Module path of the struct, e.g. `["pkg", "msg"]`.
    scope: Vec<String>,
    name: String,
    members: Vec<Member>,
}

struct Member {
    name: String,
    ty: IdlType,
    default: Option<DefaultValue>,
    line: usize,
}

#[derive(Clone, Debug)]
enum DefaultValue {
    Str(String),
    Other(String),
}

impl<'a> Parser<'a> {
    fn err(&self, reason: &str) -> SchemaError {
        let line = self
            .tokens
            .get(self.pos)
            .or_else(|| self.tokens.last())
            .map_or(self.first_line, |t| t.line);
        let shown = self
            .text
            .lines()
            .nth(line.saturating_sub(self.first_line))
            .unwrap_or("")
            .trim()
            .to_string();
        SchemaError::new(self.context, line, &shown, reason)
    }

    fn peek(&self) -> Option<&Tok> {
        self.tokens.get(self.pos).map(|t| &t.tok)
    }

    fn next(&mut self) -> Result<Tok, SchemaError> {
        let tok = self
            .tokens
            .get(self.pos)
            .map(|t| t.tok.clone())
            .ok_or_else(|| self.err("unexpected end of the IDL"))?;
        self.pos += 1;
        Ok(tok)
    }

    fn is_punct(&self, p: &str) -> bool {
        matches!(self.peek(), Some(Tok::Punct(q)) if *q == p)
    }

    fn is_ident(&self, word: &str) -> bool {
        matches!(self.peek(), Some(Tok::Ident(w)) if w == word)
    }

    fn expect_punct(&mut self, p: &str) -> Result<(), SchemaError> {
        if self.is_punct(p) {
            self.pos += 1;
            Ok(())
        } else {
            Err(self.err(&format!("expected `{p}`")))
        }
    }

    fn ident(&mut self) -> Result<String, SchemaError> {
        match self.peek() {
            Some(Tok::Ident(w)) if w.starts_with('_') => {
                Err(self.err(&format!("`{w}`: ROS 2 names start with a letter")))
            }
            Some(Tok::Ident(w)) => {
                let w = w.clone();
                self.pos += 1;
                Ok(w)
            }
            _ => Err(self.err("expected a name")),
        }
    }

    fn number(&mut self) -> Result<usize, SchemaError> {
        match self.peek() {
            Some(Tok::Number(n)) => {
                let n = n
                    .parse::<usize>()
                    .map_err(|_| self.err(&format!("`{n}` is not a size")))?;
                self.pos += 1;
                Ok(n)
            }
            _ => Err(self.err("expected a size")),
        }
    }

    fn definitions(&mut self, scope: &mut Vec<String>, top: bool) -> Result<(), SchemaError> {
        loop {
            if top && self.peek().is_none() {
                return Ok(());
            }
            if !top && self.is_punct("}") {
                return Ok(());
            }
            self.annotations()?;
            let keyword = self.ident()?;
            match keyword.as_str() {
                "module" => {
                    let name = self.ident()?;
                    self.expect_punct("{")?;
                    if scope.len() >= MAX_DEPTH {
                        return Err(self.err("modules nest too deep"));
                    }
                    scope.push(name);
                    self.definitions(scope, false)?;
                    scope.pop();
                    self.expect_punct("}")?;
                    self.expect_punct(";")?;
                }
                "struct" => self.struct_def(scope)?,
                "typedef" => {
                    let ty = self.type_spec()?;
                    let name = self.ident()?;
                    let ty = self.array_suffix(ty)?;
                    self.expect_punct(";")?;
                    let key = scoped(scope, &name);
                    self.typedefs.insert(key, ty);
                }
                "const" => {
                    let ty = self.type_spec()?;
                    let name = self.ident()?;
                    self.expect_punct("=")?;
                    let value = self.const_value()?;
                    self.expect_punct(";")?;
                    let type_text = self.msg_type_text(&ty, scope)?;
                    let value = match value {
                        DefaultValue::Str(s) => s,
                        DefaultValue::Other(v) => v,
                    };
                    self.constants
                        .entry(scope.join("::"))
                        .or_default()
                        .push(Constant {
                            name,
                            type_text,
                            value,
                        });
                }
                other => {
                    return Err(self.err(&format!(
                        "`{other}` is not supported (ROS 2 IDL: module, struct, typedef, const)"
                    )));
                }
            }
        }
    }

    /// Annotations before a definition or member; returns a `@default` value if any.
    fn annotations(&mut self) -> Result<Option<DefaultValue>, SchemaError> {
        let mut default = None;
        while self.is_punct("@") {
            self.pos += 1;
            let name = self.ident()?;
            if !self.is_punct("(") {
                continue;
            }
            self.pos += 1;
            if name == "default" {
                // `@default (value=...)` or `@default (...)`.
                if self.is_ident("value")
                    && matches!(
                        self.tokens.get(self.pos + 1).map(|t| &t.tok),
                        Some(Tok::Punct("="))
                    )
                {
                    self.pos += 2;
                }
                default = Some(self.const_value()?);
                self.expect_punct(")")?;
                continue;
            }
            let mut depth = 1;
            while depth > 0 {
                match self.next()? {
                    Tok::Punct("(") => depth += 1,
                    Tok::Punct(")") => depth -= 1,
                    _ => {}
                }
            }
        }
        Ok(default)
    }

    /// A constant or default value: a (possibly signed) number, TRUE/FALSE, a name, or string
    /// literals (adjacent ones concatenated).
    fn const_value(&mut self) -> Result<DefaultValue, SchemaError> {
        let mut sign = String::new();
        while self.is_punct("-") || self.is_punct("+") {
            if self.is_punct("-") {
                sign = if sign.is_empty() {
                    "-".into()
                } else {
                    String::new()
                };
            }
            self.pos += 1;
        }
        match self.next()? {
            Tok::Number(n) => Ok(DefaultValue::Other(format!("{sign}{n}"))),
            Tok::Ident(w) if sign.is_empty() => match w.as_str() {
                "TRUE" | "True" | "true" => Ok(DefaultValue::Other("true".to_string())),
                "FALSE" | "False" | "false" => Ok(DefaultValue::Other("false".to_string())),
                _ => Err(self.err(&format!(
                    "`{w}`: expected a literal value (references to constants are not supported)"
                ))),
            },
            Tok::Str(first) | Tok::Char(first) if sign.is_empty() => {
                let mut s = first;
                while let Some(Tok::Str(more)) = self.peek() {
                    s.push_str(more);
                    self.pos += 1;
                }
                if s.contains(['\n', '\r']) {
                    return Err(self.err("a string value with a line break (no .msg can hold it)"));
                }
                Ok(DefaultValue::Str(s))
            }
            _ => Err(self.err("expected a constant value")),
        }
    }

    fn struct_def(&mut self, scope: &[String]) -> Result<(), SchemaError> {
        let name = self.ident()?;
        if self.is_punct(";") {
            // A forward declaration.
            self.pos += 1;
            return Ok(());
        }
        if self.is_punct(":") {
            return Err(self.err("struct inheritance is not supported"));
        }
        self.expect_punct("{")?;
        let mut members = Vec::new();
        while !self.is_punct("}") {
            let default = self.annotations()?;
            let line = self.tokens.get(self.pos).map_or(0, |t| t.line);
            let ty = self.type_spec()?;
            loop {
                let member = self.ident()?;
                let member_ty = self.array_suffix(ty.clone())?;
                members.push(Member {
                    name: member,
                    ty: member_ty,
                    default: default.clone(),
                    line,
                });
                if self.is_punct(",") {
                    self.pos += 1;
                    continue;
                }
                break;
            }
            self.expect_punct(";")?;
        }
        self.expect_punct("}")?;
        self.expect_punct(";")?;
        self.structs.push(StructDef {
            scope: scope.to_vec(),
            name,
            members,
        });
        Ok(())
    }

    fn array_suffix(&mut self, ty: IdlType) -> Result<IdlType, SchemaError> {
        if !self.is_punct("[") {
            return Ok(ty);
        }
        self.pos += 1;
        let n = self.number()?;
        self.expect_punct("]")?;
        if self.is_punct("[") {
            return Err(self.err("multi-dimensional arrays are not supported by ROS 2"));
        }
        Ok(IdlType::Array(Box::new(ty), n))
    }

    fn bound(&mut self) -> Result<Option<usize>, SchemaError> {
        if !self.is_punct("<") {
            return Ok(None);
        }
        self.pos += 1;
        let n = self.number()?;
        self.expect_punct(">")?;
        Ok(Some(n))
    }

    fn type_spec(&mut self) -> Result<IdlType, SchemaError> {
        let first = self.ident()?;
        let primitive = |p| Ok(IdlType::Primitive(p));
        match first.as_str() {
            "sequence" => {
                self.expect_punct("<")?;
                if self.depth >= MAX_DEPTH {
                    return Err(self.err("sequences nest too deep"));
                }
                self.depth += 1;
                let inner = self.type_spec();
                self.depth -= 1;
                let inner = inner?;
                let bound = if self.is_punct(",") {
                    self.pos += 1;
                    Some(self.number()?)
                } else {
                    None
                };
                self.expect_punct(">")?;
                Ok(IdlType::Sequence(Box::new(inner), bound))
            }
            "string" => Ok(IdlType::String(self.bound()?)),
            "wstring" => Ok(IdlType::WString(self.bound()?)),
            "boolean" => primitive(Primitive::Bool),
            "octet" => primitive(Primitive::Byte),
            "char" => primitive(Primitive::Char),
            "int8" => primitive(Primitive::I8),
            "uint8" => primitive(Primitive::U8),
            "int16" | "short" => primitive(Primitive::I16),
            "uint16" => primitive(Primitive::U16),
            "int32" => primitive(Primitive::I32),
            "uint32" => primitive(Primitive::U32),
            "int64" => primitive(Primitive::I64),
            "uint64" => primitive(Primitive::U64),
            "float" => primitive(Primitive::F32),
            "double" => primitive(Primitive::F64),
            "long" => {
                if self.is_ident("long") {
                    self.pos += 1;
                    primitive(Primitive::I64)
                } else if self.is_ident("double") {
                    Err(self.err("`long double` is not supported"))
                } else {
                    primitive(Primitive::I32)
                }
            }
            "unsigned" => {
                let word = self.ident()?;
                match word.as_str() {
                    "short" => primitive(Primitive::U16),
                    "long" if self.is_ident("long") => {
                        self.pos += 1;
                        primitive(Primitive::U64)
                    }
                    "long" => primitive(Primitive::U32),
                    _ => Err(self.err(&format!("`unsigned {word}` is not a type"))),
                }
            }
            "wchar" => Err(self.err("`wchar` is not supported")),
            "any" | "fixed" | "map" => Err(self.err(&format!("`{first}` is not supported"))),
            _ => {
                let mut name = first;
                while self.is_punct("::") {
                    self.pos += 1;
                    name.push_str("::");
                    name.push_str(&self.ident()?);
                }
                Ok(IdlType::Named(name))
            }
        }
    }

    /// Expand a scoped name through the typedefs visible from `scope`; else it names a struct.
    fn lookup_typedef(&self, name: &str, scope: &[String]) -> Option<IdlType> {
        let name = name.trim_start_matches("::");
        for depth in (0..=scope.len()).rev() {
            let key = scoped(&scope[..depth], name);
            if let Some(t) = self.typedefs.get(&key) {
                return Some(t.clone());
            }
        }
        None
    }

    /// `a::b::C` (or `C`, relative to the struct's module) -> `a/b/C`.
    fn struct_name(&self, name: &str, scope: &[String]) -> String {
        let name = name.trim_start_matches("::");
        if name.contains("::") {
            name.replace("::", "/")
        } else {
            let mut parts: Vec<&str> = scope.iter().map(String::as_str).collect();
            parts.push(name);
            parts.join("/")
        }
    }

    /// The type with typedefs expanded (at most 64 levels deep).
    fn expand(&self, ty: &IdlType, scope: &[String], depth: usize) -> Result<IdlType, SchemaError> {
        if depth > MAX_DEPTH {
            return Err(self.err("typedefs nest too deep (a cycle?)"));
        }
        Ok(match ty {
            IdlType::Named(n) => match self.lookup_typedef(n, scope) {
                Some(t) => self.expand(&t, scope, depth + 1)?,
                None => IdlType::Named(self.struct_name(n, scope)),
            },
            IdlType::Sequence(inner, bound) => {
                IdlType::Sequence(Box::new(self.expand(inner, scope, depth + 1)?), *bound)
            }
            IdlType::Array(inner, n) => {
                IdlType::Array(Box::new(self.expand(inner, scope, depth + 1)?), *n)
            }
            other => other.clone(),
        })
    }

    fn msg_type_text(&self, ty: &IdlType, scope: &[String]) -> Result<String, SchemaError> {
        match self.expand(ty, scope, 0)? {
            IdlType::Primitive(p) => Ok(p.name().to_string()),
            IdlType::String(b) => Ok(super::bounded_text("string", b)),
            IdlType::WString(b) => Ok(super::bounded_text("wstring", b)),
            _ => Err(self.err("constants must have a primitive or string type")),
        }
    }

    /// A member's base type and cardinality, as a .msg field has them.
    fn field(
        &self,
        member: &Member,
        scope: &[String],
        owner: &str,
    ) -> Result<UnresolvedField, SchemaError> {
        let bad = |reason: String| {
            SchemaError::new(
                owner,
                member.line,
                self.text
                    .lines()
                    .nth(member.line.saturating_sub(self.first_line))
                    .unwrap_or("")
                    .trim(),
                &reason,
            )
        };
        let base_of = |t: &IdlType| -> Result<UnresolvedBase, SchemaError> {
            Ok(match t {
                IdlType::Primitive(p) => UnresolvedBase::Resolved(BaseType::Primitive(*p)),
                IdlType::String(bound) => {
                    UnresolvedBase::Resolved(BaseType::String { bound: *bound })
                }
                IdlType::WString(bound) => {
                    UnresolvedBase::Resolved(BaseType::WString { bound: *bound })
                }
                IdlType::Named(n) => UnresolvedBase::Named(n.clone()),
                _ => {
                    return Err(bad(format!(
                        "member `{}`: arrays of arrays or sequences are not supported by ROS 2",
                        member.name
                    )))
                }
            })
        };
        let (base, cardinality) = match self.expand(&member.ty, scope, 0)? {
            IdlType::Sequence(inner, bound) => (base_of(&inner)?, Cardinality::Sequence { bound }),
            IdlType::Array(inner, n) => (base_of(&inner)?, Cardinality::Fixed(n)),
            single => (base_of(&single)?, Cardinality::Single),
        };
        let default = member
            .default
            .as_ref()
            .map(|d| msg_default(d, &base, cardinality))
            .transpose()
            .map_err(|r| bad(format!("member `{}`: {r}", member.name)))?;
        Ok(UnresolvedField {
            name: member.name.clone(),
            base,
            cardinality,
            default,
        })
    }
}

fn scoped(scope: &[String], name: &str) -> String {
    if scope.is_empty() {
        name.to_string()
    } else {
        format!("{}::{name}", scope.join("::"))
    }
}

/// An IDL default as the .msg text would write it: strings quoted, arrays as `[a, b]` (rosidl
/// writes array defaults as the string `"(a, b)"`, Python tuple syntax).
fn msg_default(
    value: &DefaultValue,
    base: &UnresolvedBase,
    cardinality: Cardinality,
) -> Result<String, String> {
    let is_string = matches!(
        base,
        UnresolvedBase::Resolved(BaseType::String { .. } | BaseType::WString { .. })
    );
    let literal = |word: &str| -> Result<String, String> {
        match word {
            "True" | "TRUE" | "true" => Ok("true".to_string()),
            "False" | "FALSE" | "false" => Ok("false".to_string()),
            w if !w.is_empty() && w.parse::<f64>().is_ok() => Ok(w.to_string()),
            w => Err(format!("default `{w}` is not a number or a bool")),
        }
    };
    if cardinality == Cardinality::Single {
        return match value {
            DefaultValue::Str(s) if is_string => Ok(quote_string(s)),
            DefaultValue::Str(s) | DefaultValue::Other(s) => literal(s.trim()),
        };
    }
    let text = match value {
        DefaultValue::Str(s) | DefaultValue::Other(s) => s.trim(),
    };
    let inner = text
        .strip_prefix('(')
        .and_then(|t| t.strip_suffix(')'))
        .or_else(|| text.strip_prefix('[').and_then(|t| t.strip_suffix(']')))
        .ok_or_else(|| format!("array default `{text}` is not `(a, b, ...)`"))?;
    let mut items = Vec::new();
    let mut rest = inner.trim();
    while !rest.is_empty() {
        let (item, after) = if rest.starts_with('\'') || rest.starts_with('"') {
            let (s, len) = string_literal(rest)?;
            (serde_json::Value::String(s).to_string(), &rest[len..])
        } else {
            let end = rest.find(',').unwrap_or(rest.len());
            (literal(rest[..end].trim())?, &rest[end..])
        };
        items.push(item);
        rest = after.trim_start();
        rest = rest.strip_prefix(',').unwrap_or(rest).trim_start();
    }
    Ok(format!("[{}]", items.join(", ")))
}

/// Parse one IDL text; returns every struct it defines as `pkg/kind/Name` (constants of a
/// `<Name>_Constants` module attached to `Name`; a service's `_Request`/`_Response` pair also
/// gives its `_Event`).
pub(super) fn parse_idl(
    context: &str,
    first_line: usize,
    text: &str,
) -> Result<Vec<(String, ParsedType)>, SchemaError> {
    let tokens = tokenize(text, first_line, context)?;
    let mut parser = Parser {
        tokens,
        pos: 0,
        context,
        text,
        first_line,
        typedefs: BTreeMap::new(),
        structs: Vec::new(),
        constants: BTreeMap::new(),
        depth: 0,
    };
    parser.definitions(&mut Vec::new(), true)?;
    let mut out = Vec::new();
    for s in &parser.structs {
        let name = parser.struct_name(&s.name, &s.scope);
        let mut fields = s
            .members
            .iter()
            .map(|m| parser.field(m, &s.scope, &name))
            .collect::<Result<Vec<_>, _>>()?;
        // rosidl's placeholder member of an empty message: the .msg has no fields.
        if fields.len() == 1
            && fields[0].name == "structure_needs_at_least_one_member"
            && matches!(
                fields[0].base,
                UnresolvedBase::Resolved(BaseType::Primitive(Primitive::U8))
            )
            && fields[0].cardinality == Cardinality::Single
        {
            fields.clear();
        }
        let constants = parser
            .constants
            .get(&scoped(&s.scope, &format!("{}_Constants", s.name)))
            .cloned()
            .unwrap_or_default();
        out.push((name, ParsedType { fields, constants }));
    }
    let names: Vec<String> = out.iter().map(|(n, _)| n.clone()).collect();
    for name in &names {
        if let Some(service) = name.strip_suffix("_Request") {
            let event = format!("{service}_Event");
            if service.split('/').nth(1) == Some("srv")
                && names.iter().any(|n| *n == format!("{service}_Response"))
                && !names.contains(&event)
            {
                out.push((event, service_event(service)));
            }
        }
    }
    Ok(out)
}
