//! ros2msg schema text -> resolved message types.
//!
//! A definition text is the root type's fields followed by its dependencies, each after a line of
//! `=` characters and a `MSG: pkg/Name` header (the layout rosbag2 stores in MCAP schemas and in
//! the sqlite3 `message_definitions` table). Service and action definitions are split at `---`
//! lines into `Name_Request`/`Name_Response` and `Name_Goal`/`Name_Result`/`Name_Feedback`.

use std::collections::{BTreeMap, HashSet};
use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::{Arc, OnceLock};

use crate::error::SchemaError;
use crate::lookup::SearchPath;

mod idl;

/// A CDR primitive type. `byte` and `char` are unsigned 8-bit values on the wire.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Primitive {
    Bool,
    Byte,
    Char,
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
    F32,
    F64,
}

impl Primitive {
    pub fn from_name(name: &str) -> Option<Self> {
        Some(match name {
            "bool" => Self::Bool,
            "byte" => Self::Byte,
            "char" => Self::Char,
            "int8" => Self::I8,
            "uint8" => Self::U8,
            "int16" => Self::I16,
            "uint16" => Self::U16,
            "int32" => Self::I32,
            "uint32" => Self::U32,
            "int64" => Self::I64,
            "uint64" => Self::U64,
            "float32" => Self::F32,
            "float64" => Self::F64,
            _ => return None,
        })
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Bool => "bool",
            Self::Byte => "byte",
            Self::Char => "char",
            Self::I8 => "int8",
            Self::U8 => "uint8",
            Self::I16 => "int16",
            Self::U16 => "uint16",
            Self::I32 => "int32",
            Self::U32 => "uint32",
            Self::I64 => "int64",
            Self::U64 => "uint64",
            Self::F32 => "float32",
            Self::F64 => "float64",
        }
    }

    /// Size on the wire, which is also its CDR alignment.
    pub fn size(self) -> usize {
        match self {
            Self::Bool | Self::Byte | Self::Char | Self::I8 | Self::U8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::I32 | Self::U32 | Self::F32 => 4,
            Self::I64 | Self::U64 | Self::F64 => 8,
        }
    }
}

/// The element type of a field.
#[derive(Clone, Debug)]
pub enum BaseType {
    Primitive(Primitive),
    /// `string` or `string<=N`.
    String {
        bound: Option<usize>,
    },
    /// `wstring` or `wstring<=N`: on the wire a u32 count of UTF-16 code units, then the units.
    WString {
        bound: Option<usize>,
    },
    Message(Arc<MessageType>),
}

impl BaseType {
    fn text(&self) -> String {
        match self {
            Self::Primitive(p) => p.name().to_string(),
            Self::String { bound } => bounded_text("string", *bound),
            Self::WString { bound } => bounded_text("wstring", *bound),
            Self::Message(m) => short_type_name(&m.name),
        }
    }
}

fn bounded_text(name: &str, bound: Option<usize>) -> String {
    match bound {
        Some(n) => format!("{name}<={n}"),
        None => name.to_string(),
    }
}

/// Whether a field holds one element, a fixed array, or a (bounded) sequence.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cardinality {
    Single,
    Fixed(usize),
    Sequence { bound: Option<usize> },
}

#[derive(Clone, Debug)]
pub struct Field {
    pub name: String,
    pub base: BaseType,
    pub cardinality: Cardinality,
    /// The default value as written in the definition (string defaults keep their quotes).
    pub default: Option<String>,
}

impl Field {
    pub fn type_text(&self) -> String {
        let base = self.base.text();
        match self.cardinality {
            Cardinality::Single => base,
            Cardinality::Fixed(n) => format!("{base}[{n}]"),
            Cardinality::Sequence { bound: None } => format!("{base}[]"),
            Cardinality::Sequence { bound: Some(n) } => format!("{base}[<={n}]"),
        }
    }
}

#[derive(Clone, Debug)]
pub struct Constant {
    pub name: String,
    pub type_text: String,
    /// The value as written (string constants without their quotes).
    pub value: String,
}

/// A fully resolved message type: every nested type is resolved too.
#[derive(Debug)]
pub struct MessageType {
    /// Normalised name, `pkg/msg/Name` (or `pkg/srv/Name_Request` and the like).
    pub name: String,
    pub fields: Vec<Field>,
    pub constants: Vec<Constant>,
}

impl MessageType {
    pub fn field_index(&self, name: &str) -> Option<usize> {
        self.fields.iter().position(|f| f.name == name)
    }

    /// The complete ros2msg text of this type and all its dependencies, in the layout rosbag2
    /// embeds in MCAP schemas.
    pub fn definition_text(&self) -> String {
        let mut out = String::new();
        self.write_block(&mut out);
        let mut seen = HashSet::new();
        let mut order = Vec::new();
        collect_dependencies(self, &mut seen, &mut order);
        for dep in order {
            out.push_str(&"=".repeat(80));
            out.push('\n');
            let _ = writeln!(out, "MSG: {}", short_type_name(&dep.name));
            dep.write_block(&mut out);
        }
        out
    }

    fn write_block(&self, out: &mut String) {
        for c in &self.constants {
            let value = if c.type_text.contains("string") {
                quote_string(&c.value)
            } else {
                c.value.clone()
            };
            let _ = writeln!(out, "{} {}={}", c.type_text, c.name, value);
        }
        for f in &self.fields {
            match &f.default {
                Some(d) => {
                    let _ = writeln!(out, "{} {} {}", f.type_text(), f.name, d);
                }
                None => {
                    let _ = writeln!(out, "{} {}", f.type_text(), f.name);
                }
            }
        }
    }
}

fn quote_string(value: &str) -> String {
    let mut out = String::from("\"");
    for ch in value.chars() {
        if ch == '"' || ch == '\\' {
            out.push('\\');
        }
        out.push(ch);
    }
    out.push('"');
    out
}

fn collect_dependencies<'a>(
    ty: &'a MessageType,
    seen: &mut HashSet<&'a str>,
    order: &mut Vec<&'a MessageType>,
) {
    for f in &ty.fields {
        if let BaseType::Message(m) = &f.base {
            if seen.insert(m.name.as_str()) {
                order.push(m);
                collect_dependencies(m, seen, order);
            }
        }
    }
}

/// `pkg/msg/Name` -> `pkg/Name` (the spelling used in `MSG:` headers and field types); other
/// interface kinds keep their full name (`pkg/srv/Name_Request`), so a service event written
/// and read back has the same nested type names.
pub fn short_type_name(name: &str) -> String {
    match name.split('/').collect::<Vec<_>>().as_slice() {
        [pkg, "msg", n] => format!("{pkg}/{n}"),
        _ => name.to_string(),
    }
}

/// `pkg/Name` -> `pkg/msg/Name`; full names pass through.
pub fn normalize_type_name(name: &str) -> String {
    let name = name.trim();
    match name.split('/').collect::<Vec<_>>().as_slice() {
        [pkg, n] => format!("{pkg}/msg/{n}"),
        _ => name.to_string(),
    }
}

#[derive(Clone, Debug)]
enum UnresolvedBase {
    Resolved(BaseType),
    Named(String),
}

#[derive(Clone, Debug)]
struct UnresolvedField {
    name: String,
    base: UnresolvedBase,
    cardinality: Cardinality,
    default: Option<String>,
}

#[derive(Clone, Debug)]
pub(crate) struct ParsedType {
    fields: Vec<UnresolvedField>,
    constants: Vec<Constant>,
}

/// Where a resolved type came from, in the order ROS looks: the bag's own definition, then
/// `--msg-path` folders, then the share folders of `AMENT_PREFIX_PATH`, then the built-in store.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum TypeSource {
    /// The definition text handed to the registry (from the bag or the caller).
    Definition,
    /// `.msg`/`.srv`/`.action` files under a folder the user named (`--msg-path`).
    MsgPath(PathBuf),
    /// `.msg`/`.srv`/`.action` files under `<prefix>/share` of an `AMENT_PREFIX_PATH` entry.
    AmentPrefixPath(PathBuf),
    /// The built-in store of common ROS 2 types, used where no definition was given.
    BuiltIn,
}

impl TypeSource {
    /// Lookup order: a resolved type reports the last source any of its parts came from.
    fn rank(&self) -> u8 {
        match self {
            Self::Definition => 0,
            Self::MsgPath(_) => 1,
            Self::AmentPrefixPath(_) => 2,
            Self::BuiltIn => 3,
        }
    }
}

impl std::fmt::Display for TypeSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Definition => f.write_str("the bag"),
            Self::MsgPath(dir) => write!(f, "--msg-path {}", dir.display()),
            Self::AmentPrefixPath(dir) => write!(f, "AMENT_PREFIX_PATH ({})", dir.display()),
            Self::BuiltIn => f.write_str("the built-in store"),
        }
    }
}

/// Parsed ros2msg definitions, resolvable into [`MessageType`]s.
#[derive(Clone, Debug, Default)]
pub struct TypeRegistry {
    parsed: BTreeMap<String, ParsedType>,
    /// Folders of `.msg`/`.srv` files searched, in order, for names this registry does not define.
    search: Option<Arc<SearchPath>>,
    /// Fall back to the built-in store for names neither this registry nor `search` define.
    use_builtin: bool,
}

impl TypeRegistry {
    /// An empty registry that falls back to the built-in store.
    pub fn new() -> Self {
        Self {
            parsed: BTreeMap::new(),
            search: None,
            use_builtin: true,
        }
    }

    /// An empty registry that falls back to `search` (`--msg-path`, `AMENT_PREFIX_PATH`), then
    /// to the built-in store.
    pub fn with_search_path(search: Arc<SearchPath>) -> Self {
        Self {
            parsed: BTreeMap::new(),
            search: Some(search),
            use_builtin: true,
        }
    }

    /// A registry that only knows what is added to it.
    pub fn without_builtin() -> Self {
        Self::default()
    }

    /// Take the parsed blocks out (for the search path's per-file cache).
    pub(crate) fn into_parsed(self) -> BTreeMap<String, ParsedType> {
        self.parsed
    }

    /// Parse one interface file's text (`.msg`, `.srv` or `.action`) as type `name`.
    pub(crate) fn parse_file(name: &str, text: &str) -> Result<Self, SchemaError> {
        let mut registry = Self::without_builtin();
        let lines: Vec<&str> = text.lines().collect();
        registry.add_block(name, 1, &lines)?;
        Ok(registry)
    }

    /// The registry of built-in common ROS 2 types (parsed once).
    pub fn builtin() -> &'static TypeRegistry {
        static STORE: OnceLock<TypeRegistry> = OnceLock::new();
        STORE.get_or_init(|| {
            let mut store = TypeRegistry::without_builtin();
            store
                .add_definition_blocks(None, crate::builtin::BUILTIN_DEFINITIONS)
                .expect("the built-in type store parses");
            for (name, text) in crate::builtin::PROJECT_DEFINITIONS {
                store
                    .add_definition(name, text)
                    .expect("the project's .msg files parse");
            }
            store
        })
    }

    /// Parse a definition text for `type_name` (root fields first, then `MSG:` blocks).
    pub fn add_definition(&mut self, type_name: &str, text: &str) -> Result<(), SchemaError> {
        self.add_definition_blocks(Some(&normalize_type_name(type_name)), text)
    }

    /// Parse a `ros2idl` definition for `type_name`: IDL texts, each after a line of `=`
    /// characters and an `IDL: pkg/kind/Name` header (the layout rosbag2 stores), or one IDL
    /// text without a header. Every struct they define is added (named by its modules,
    /// `pkg::msg::Name` -> `pkg/msg/Name`); `type_name` must be one of them.
    pub fn add_idl_definition(&mut self, type_name: &str, text: &str) -> Result<(), SchemaError> {
        let root = normalize_type_name(type_name);
        for (first_line, block) in idl_blocks(text) {
            for (name, parsed) in idl::parse_idl(&root, first_line, &block)? {
                self.parsed.insert(name, parsed);
            }
        }
        if !self.parsed.contains_key(&root) {
            return Err(SchemaError::new(
                &root,
                1,
                "",
                &format!("the IDL definition has no struct {root}"),
            ));
        }
        Ok(())
    }

    /// Parse one `.idl` file (from a share tree) as the types it defines.
    pub(crate) fn parse_idl_file(name: &str, text: &str) -> Result<Self, SchemaError> {
        let mut registry = Self::without_builtin();
        for (type_name, parsed) in idl::parse_idl(name, 1, text)? {
            registry.parsed.insert(type_name, parsed);
        }
        Ok(registry)
    }

    pub fn contains(&self, type_name: &str) -> bool {
        self.parsed.contains_key(&normalize_type_name(type_name))
    }

    /// Resolve a type and everything it references.
    pub fn resolve(&self, type_name: &str) -> Result<Arc<MessageType>, SchemaError> {
        self.resolve_with_source(type_name).map(|(ty, _)| ty)
    }

    /// Resolve a type, telling where its definition came from: where the type itself was found,
    /// or, for a type the given text defines, the last source in lookup order that any part of
    /// it came from (so `Definition` means the given text defined all of it).
    pub fn resolve_with_source(
        &self,
        type_name: &str,
    ) -> Result<(Arc<MessageType>, TypeSource), SchemaError> {
        let name = normalize_type_name(type_name);
        let mut cache = BTreeMap::new();
        let mut source = TypeSource::Definition;
        let ty = self.resolve_inner(&name, &mut cache, &mut Vec::new(), &mut source)?;
        // Where the type itself was found; for a given text, whether it was complete.
        match self.lookup(&name) {
            Some((_, root)) if root != TypeSource::Definition => Ok((ty, root)),
            _ => Ok((ty, source)),
        }
    }

    fn lookup(&self, name: &str) -> Option<(&ParsedType, TypeSource)> {
        if let Some(p) = self.parsed.get(name) {
            return Some((p, TypeSource::Definition));
        }
        if let Some(found) = self.search.as_deref().and_then(|s| s.lookup(name)) {
            return Some(found);
        }
        if self.use_builtin {
            return TypeRegistry::builtin()
                .parsed
                .get(name)
                .map(|p| (p, TypeSource::BuiltIn));
        }
        None
    }

    fn resolve_inner(
        &self,
        name: &str,
        cache: &mut BTreeMap<String, Arc<MessageType>>,
        stack: &mut Vec<String>,
        source: &mut TypeSource,
    ) -> Result<Arc<MessageType>, SchemaError> {
        if let Some(t) = cache.get(name) {
            return Ok(t.clone());
        }
        if stack.iter().any(|s| s == name) {
            return Err(SchemaError::new(name, 0, "", "type refers to itself"));
        }
        let (parsed, found_in) = self.lookup(name).ok_or_else(|| {
            let context = stack.last().cloned().unwrap_or_else(|| name.to_string());
            let searched = if self.search.as_deref().is_some_and(|s| !s.is_empty()) {
                ", the --msg-path and AMENT_PREFIX_PATH folders"
            } else {
                ""
            };
            SchemaError::new(
                &context,
                0,
                "",
                &format!(
                    "unknown type `{name}`: no definition given{searched} and not in the built-in store"
                ),
            )
        })?;
        if found_in.rank() > source.rank() {
            *source = found_in;
        }
        stack.push(name.to_string());
        let mut fields = Vec::with_capacity(parsed.fields.len());
        for f in &parsed.fields {
            let base = match &f.base {
                UnresolvedBase::Resolved(b) => b.clone(),
                UnresolvedBase::Named(n) => {
                    let target = self.qualify(n, name);
                    BaseType::Message(self.resolve_inner(&target, cache, stack, source)?)
                }
            };
            fields.push(Field {
                name: f.name.clone(),
                base,
                cardinality: f.cardinality,
                default: f.default.clone(),
            });
        }
        stack.pop();
        let ty = Arc::new(MessageType {
            name: name.to_string(),
            fields,
            constants: parsed.constants.clone(),
        });
        cache.insert(name.to_string(), ty.clone());
        Ok(ty)
    }

    /// Qualify a field's type name as seen from the type `context` (`pkg/kind/Name`).
    fn qualify(&self, field_type: &str, context: &str) -> String {
        let parts: Vec<&str> = field_type.split('/').collect();
        match parts.as_slice() {
            [pkg, n] => format!("{pkg}/msg/{n}"),
            [n] => {
                let ctx: Vec<&str> = context.split('/').collect();
                let (pkg, kind) = match ctx.as_slice() {
                    [pkg, kind, _] => (*pkg, *kind),
                    _ => (ctx[0], "msg"),
                };
                let same_kind = format!("{pkg}/{kind}/{n}");
                let same_package = format!("{pkg}/msg/{n}");
                if self.lookup(&same_kind).is_some() {
                    same_kind
                } else if self.lookup(&same_package).is_none() && *n == "Header" {
                    // ROS 1 style: a bare `Header` is std_msgs/Header.
                    "std_msgs/msg/Header".to_string()
                } else {
                    same_package
                }
            }
            _ => field_type.to_string(),
        }
    }

    /// Parse text made of blocks: the first belongs to `root` (or, with no root, must itself
    /// start with a `MSG:` header).
    fn add_definition_blocks(&mut self, root: Option<&str>, text: &str) -> Result<(), SchemaError> {
        let mut blocks: Vec<(Option<String>, usize, Vec<&str>)> =
            vec![(root.map(str::to_string), 1, Vec::new())];
        for (index, line) in text.lines().enumerate() {
            let trimmed = line.trim();
            if trimmed.len() >= 3 && trimmed.bytes().all(|b| b == b'=') {
                blocks.push((None, index + 2, Vec::new()));
                continue;
            }
            let block = blocks.last_mut().expect("at least one block");
            if block.0.is_none() && block.2.iter().all(|l| is_blank(l)) {
                if let Some(name) = trimmed.strip_prefix("MSG:") {
                    block.0 = Some(normalize_type_name(name));
                    block.1 = index + 2;
                    continue;
                }
            }
            block.2.push(line);
        }
        for (name, first_line, lines) in blocks {
            let name = match name {
                Some(n) => n,
                None if lines.iter().all(|l| is_blank(l)) => continue,
                None => {
                    let context = root.unwrap_or("definition");
                    return Err(SchemaError::new(
                        context,
                        first_line,
                        lines.iter().find(|l| !is_blank(l)).copied().unwrap_or(""),
                        "a block after a `===` separator must start with `MSG: pkg/Name`",
                    ));
                }
            };
            self.add_block(&name, first_line, &lines)?;
        }
        Ok(())
    }

    fn add_block(
        &mut self,
        name: &str,
        first_line: usize,
        lines: &[&str],
    ) -> Result<(), SchemaError> {
        let mut parts: Vec<(usize, Vec<&str>)> = vec![(first_line, Vec::new())];
        for (i, line) in lines.iter().enumerate() {
            if line.trim() == "---" {
                parts.push((first_line + i + 1, Vec::new()));
            } else {
                parts.last_mut().expect("one part").1.push(line);
            }
        }
        let suffixes: &[&str] = match parts.len() {
            1 => &[""],
            2 => &["_Request", "_Response"],
            3 => &["_Goal", "_Result", "_Feedback"],
            _ => {
                return Err(SchemaError::new(
                    name,
                    first_line,
                    "---",
                    "more than two `---` separators",
                ));
            }
        };
        let (pkg, rest) = name.split_once('/').unwrap_or(("", name));
        let mut base = rest.rsplit('/').next().unwrap_or(rest);
        if parts.len() == 2 {
            // A service event topic's schema may be the .srv text under the event's own name.
            base = base.strip_suffix("_Event").unwrap_or(base);
        }
        for ((start, part), suffix) in parts.iter().zip(suffixes) {
            let part_name = if suffix.is_empty() {
                name.to_string()
            } else {
                let kind = if parts.len() == 2 { "srv" } else { "action" };
                format!("{pkg}/{kind}/{base}{suffix}")
            };
            let parsed = parse_block(&part_name, *start, part)?;
            self.parsed.insert(part_name, parsed);
        }
        if parts.len() == 2 {
            let service = format!("{pkg}/srv/{base}");
            self.parsed
                .insert(format!("{service}_Event"), service_event(&service));
        }
        Ok(())
    }
}

/// A `ros2idl` text split into its IDL texts (first line number, text), headers dropped.
fn idl_blocks(text: &str) -> Vec<(usize, String)> {
    let mut blocks = vec![(1, String::new())];
    for (index, line) in text.lines().enumerate() {
        let trimmed = line.trim();
        if trimmed.len() >= 3 && trimmed.bytes().all(|b| b == b'=') {
            blocks.push((index + 2, String::new()));
            continue;
        }
        let block = blocks.last_mut().expect("at least one block");
        if trimmed.starts_with("IDL:") && block.1.trim().is_empty() {
            *block = (index + 2, String::new());
            continue;
        }
        if block.1.is_empty() && trimmed.is_empty() {
            block.0 = index + 2;
            continue;
        }
        block.1.push_str(line);
        block.1.push('\n');
    }
    blocks.retain(|(_, b)| !b.trim().is_empty());
    blocks
}

/// The event type rosidl generates for a service (`pkg/srv/Name_Event`), which rosbag2 records on
/// `/<service>/_service_event`: the event info, then the request and the response, each present
/// or not (a sequence of at most one).
fn service_event(service: &str) -> ParsedType {
    let field = |name: &str, ty: String, cardinality| UnresolvedField {
        name: name.to_string(),
        base: UnresolvedBase::Named(ty),
        cardinality,
        default: None,
    };
    let one = Cardinality::Sequence { bound: Some(1) };
    ParsedType {
        fields: vec![
            field(
                "info",
                "service_msgs/msg/ServiceEventInfo".to_string(),
                Cardinality::Single,
            ),
            field("request", format!("{service}_Request"), one),
            field("response", format!("{service}_Response"), one),
        ],
        constants: Vec::new(),
    }
}

fn is_blank(line: &str) -> bool {
    let t = line.trim();
    t.is_empty() || t.starts_with('#')
}

fn parse_block(
    type_name: &str,
    first_line: usize,
    lines: &[&str],
) -> Result<ParsedType, SchemaError> {
    let mut fields = Vec::new();
    let mut constants = Vec::new();
    for (i, raw) in lines.iter().enumerate() {
        let line_no = first_line + i;
        let err = |reason: &str| SchemaError::new(type_name, line_no, raw, reason);
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let (type_token, rest) = split_token(line);
        let rest = rest.trim_start();
        let name_len = rest
            .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
            .unwrap_or(rest.len());
        let field_name = &rest[..name_len];
        if field_name.is_empty() || !field_name.starts_with(|c: char| c.is_ascii_alphabetic()) {
            return Err(err("expected `type name`: missing or invalid field name"));
        }
        let after = rest[name_len..].trim_start();
        let (base, cardinality) = parse_type(type_token).map_err(|r| err(&r))?;
        let is_string = matches!(
            base,
            UnresolvedBase::Resolved(BaseType::String { .. } | BaseType::WString { .. })
        );
        if let Some(value) = after.strip_prefix('=') {
            if cardinality != Cardinality::Single {
                return Err(err("constants cannot be arrays"));
            }
            if matches!(base, UnresolvedBase::Named(_)) {
                return Err(err("constants must have a primitive or string type"));
            }
            let value = if is_string {
                unquote(value.trim()).map_err(|r| err(&r))?
            } else {
                strip_comment(value).trim().to_string()
            };
            if value.is_empty() && !is_string {
                return Err(err("constant without a value"));
            }
            constants.push(Constant {
                name: field_name.to_string(),
                type_text: type_token.to_string(),
                value,
            });
            continue;
        }
        let default = if is_string && cardinality == Cardinality::Single {
            let v = after.trim();
            if v.is_empty() || v.starts_with('#') {
                None
            } else if v.starts_with('"') || v.starts_with('\'') {
                let end = quoted_end(v).map_err(|r| err(&r))?;
                Some(v[..end].to_string())
            } else {
                Some(strip_comment(v).trim().to_string())
            }
        } else {
            let v = strip_comment(after).trim();
            (!v.is_empty()).then(|| v.to_string())
        };
        if !after.is_empty() && !after.starts_with('#') && default.is_none() {
            return Err(err("unexpected text after the field name"));
        }
        fields.push(UnresolvedField {
            name: field_name.to_string(),
            base,
            cardinality,
            default,
        });
    }
    Ok(ParsedType { fields, constants })
}

fn split_token(line: &str) -> (&str, &str) {
    match line.find(char::is_whitespace) {
        Some(i) => (&line[..i], &line[i..]),
        None => (line, ""),
    }
}

fn strip_comment(text: &str) -> &str {
    text.split('#').next().unwrap_or("")
}

/// Byte index just past the closing quote of a quoted string at the start of `text`.
fn quoted_end(text: &str) -> Result<usize, String> {
    let quote = text.chars().next().ok_or("empty string value")?;
    let mut escaped = false;
    for (i, ch) in text.char_indices().skip(1) {
        if escaped {
            escaped = false;
        } else if ch == '\\' {
            escaped = true;
        } else if ch == quote {
            return Ok(i + ch.len_utf8());
        }
    }
    Err("unterminated string".to_string())
}

fn unquote(text: &str) -> Result<String, String> {
    if !(text.starts_with('"') || text.starts_with('\'')) {
        return Ok(text.to_string());
    }
    let end = quoted_end(text)?;
    let inner = &text[1..end - 1];
    let mut out = String::with_capacity(inner.len());
    let mut escaped = false;
    for ch in inner.chars() {
        if escaped {
            out.push(ch);
            escaped = false;
        } else if ch == '\\' {
            escaped = true;
        } else {
            out.push(ch);
        }
    }
    Ok(out)
}

fn parse_bound(text: &str, what: &str) -> Result<usize, String> {
    text.trim()
        .parse::<usize>()
        .map_err(|_| format!("invalid {what} `{text}`"))
}

fn parse_type(token: &str) -> Result<(UnresolvedBase, Cardinality), String> {
    let (base_text, cardinality) = match token.find('[') {
        Some(open) => {
            let inner = token[open + 1..]
                .strip_suffix(']')
                .ok_or_else(|| format!("unclosed `[` in type `{token}`"))?;
            let cardinality = if inner.is_empty() {
                Cardinality::Sequence { bound: None }
            } else if let Some(bound) = inner.strip_prefix("<=") {
                Cardinality::Sequence {
                    bound: Some(parse_bound(bound, "sequence bound")?),
                }
            } else {
                Cardinality::Fixed(parse_bound(inner, "array size")?)
            };
            (&token[..open], cardinality)
        }
        None => (token, Cardinality::Single),
    };
    let string_bound = |prefix: &str| -> Result<Option<Option<usize>>, String> {
        if base_text == prefix {
            return Ok(Some(None));
        }
        match base_text
            .strip_prefix(prefix)
            .and_then(|r| r.strip_prefix("<="))
        {
            Some(b) => Ok(Some(Some(parse_bound(b, "string bound")?))),
            None => Ok(None),
        }
    };
    let base = if let Some(p) = Primitive::from_name(base_text) {
        UnresolvedBase::Resolved(BaseType::Primitive(p))
    } else if let Some(bound) = string_bound("wstring")? {
        UnresolvedBase::Resolved(BaseType::WString { bound })
    } else if let Some(bound) = string_bound("string")? {
        UnresolvedBase::Resolved(BaseType::String { bound })
    } else if !base_text.is_empty()
        && base_text.starts_with(|c: char| c.is_ascii_alphabetic())
        && base_text
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '/')
        && base_text.split('/').count() <= 3
        && base_text.split('/').all(|s| !s.is_empty())
    {
        UnresolvedBase::Named(base_text.to_string())
    } else {
        return Err(format!("invalid type `{token}`"));
    };
    Ok((base, cardinality))
}
