//! Expert state extraction: a mapping file names the topics and fields that form the state
//! vector; messages are decoded, aligned in time to a reference topic, split into episodes,
//! scaled, and returned as trajectories of consecutive states. See bags/README.md for the file.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::Deserialize;

use crate::bag::{Bag, MessageFilter};
use crate::cdr;
use crate::error::BagError;
use crate::lookup::SearchPath;
use crate::schema::{BaseType, Cardinality, MessageType};
use crate::value::{Array, Message, Value};

#[derive(Debug, thiserror::Error)]
pub enum StatesError {
    #[error("{}: {reason}", path.display())]
    Mapping {
        path: std::path::PathBuf,
        reason: String,
    },
    #[error(transparent)]
    Bag(#[from] BagError),
    #[error("topic {topic}, field `{field}` at log time {log_time_ns} ns: {reason}")]
    Field {
        topic: String,
        field: String,
        log_time_ns: u64,
        reason: String,
    },
}

/// A number or one number per dimension of a source.
#[derive(Clone, Debug, Deserialize)]
#[serde(untagged)]
pub enum PerDimension {
    One(f64),
    Each(Vec<f64>),
}

/// One topic contributing fields to the state vector.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Source {
    pub topic: String,
    /// Field paths: `a.b.c`, `a[3]`, `a[0:6]` (end exclusive), `a[2].x`, or a fixed array `a`.
    pub fields: Vec<String>,
    /// state = raw * scale + offset.
    pub scale: Option<PerDimension>,
    pub offset: Option<PerDimension>,
}

#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum AlignMethod {
    /// The sample closest in time (before or after).
    #[default]
    Nearest,
    /// The latest sample at or before the reference time.
    Previous,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Alignment {
    /// The topic whose messages define the state times (default: the first source's topic).
    pub reference: Option<String>,
    #[serde(default)]
    pub method: AlignMethod,
    /// Samples further than this from the reference time do not count (default 0.05 s).
    #[serde(default = "default_tolerance")]
    pub tolerance_s: f64,
}

fn default_tolerance() -> f64 {
    0.05
}

impl Default for Alignment {
    fn default() -> Self {
        Self {
            reference: None,
            method: AlignMethod::default(),
            tolerance_s: default_tolerance(),
        }
    }
}

/// A field whose value change starts a new episode.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EpisodeField {
    pub topic: String,
    pub field: String,
}

#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Episodes {
    /// A new episode when consecutive reference times are further apart than this.
    pub gap_s: Option<f64>,
    /// A new episode when this field's value (latest sample) changes.
    pub field: Option<EpisodeField>,
    /// A new episode at each message on this topic.
    pub topic: Option<String>,
    /// A new episode after this many states (a live driver's stream cut into trajectories of
    /// this length; in a bag, as many as fit).
    pub states: Option<usize>,
}

/// The mapping file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mapping {
    #[serde(deserialize_with = "sources")]
    pub state: Vec<Source>,
    #[serde(default)]
    pub alignment: Alignment,
    #[serde(default)]
    pub episodes: Episodes,
}

/// `state` is a list of sources, or the compact form: a table from topic to its fields, as
/// one comma-separated string or a list (`/joint_states: "position[0:6], velocity[0:6]"`),
/// in file order.
fn sources<'de, D: serde::Deserializer<'de>>(deserializer: D) -> Result<Vec<Source>, D::Error> {
    struct Visitor;

    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Fields {
        Text(String),
        List(Vec<String>),
    }

    impl<'de> serde::de::Visitor<'de> for Visitor {
        type Value = Vec<Source>;

        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("a list of {topic, fields} sources, or a table from topic to fields")
        }

        fn visit_seq<A: serde::de::SeqAccess<'de>>(
            self,
            mut seq: A,
        ) -> Result<Self::Value, A::Error> {
            let mut out = Vec::new();
            while let Some(source) = seq.next_element::<Source>()? {
                out.push(source);
            }
            Ok(out)
        }

        fn visit_map<A: serde::de::MapAccess<'de>>(
            self,
            mut map: A,
        ) -> Result<Self::Value, A::Error> {
            let mut out = Vec::new();
            while let Some((topic, fields)) = map.next_entry::<String, Fields>()? {
                let fields = match fields {
                    Fields::Text(text) => split_outside(&text, ',')
                        .into_iter()
                        .map(|f| f.trim().to_string())
                        .filter(|f| !f.is_empty())
                        .collect(),
                    Fields::List(list) => list,
                };
                out.push(Source {
                    topic,
                    fields,
                    scale: None,
                    offset: None,
                });
            }
            Ok(out)
        }
    }

    deserializer.deserialize_any(Visitor)
}

impl Mapping {
    /// Read a TOML (`.toml`) or YAML (`.yaml`, `.yml`) mapping file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, StatesError> {
        let path = path.as_ref();
        let err = |reason: String| StatesError::Mapping {
            path: path.to_path_buf(),
            reason,
        };
        let text = crate::input_file::read_text_capped(
            path,
            "a mapping file",
            crate::input_file::MAX_MAPPING_BYTES,
        )
        .map_err(|e| match e {
            BagError::InputFile { reason, .. } => err(reason),
            BagError::Io { source, .. } => err(source.to_string()),
            other => err(other.to_string()),
        })?;
        let yaml = matches!(
            path.extension().and_then(|e| e.to_str()),
            Some("yaml" | "yml")
        );
        let mapping: Mapping = if yaml {
            serde_yaml::from_str(&text).map_err(|e| err(e.to_string()))?
        } else {
            toml::from_str(&text).map_err(|e| err(e.to_string().replace('\n', " ")))?
        };
        if mapping.state.is_empty() {
            return Err(err("no [[state]] sources".to_string()));
        }
        if let Some(states) = mapping.episodes.states {
            if states < 2 {
                return Err(err(format!(
                    "[episodes] states = {states}: an episode needs 2 states or more"
                )));
            }
        }
        Ok(mapping)
    }
}

/// One episode: states at consecutive reference times.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    pub log_times_ns: Vec<u64>,
    pub states: Vec<Vec<f64>>,
}

impl Trajectory {
    /// (s_t, s_{t+1}) pairs.
    pub fn transitions(&self) -> impl Iterator<Item = (&[f64], &[f64])> {
        self.states
            .windows(2)
            .map(|w| (w[0].as_slice(), w[1].as_slice()))
    }

    pub fn states_f32(&self) -> Vec<Vec<f32>> {
        self.states
            .iter()
            .map(|s| s.iter().map(|x| *x as f32).collect())
            .collect()
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    pub episodes: usize,
    pub states_per_episode: Vec<usize>,
    pub transitions: usize,
    /// Per dimension, over every state.
    pub mean: Vec<f64>,
    pub std: Vec<f64>,
    /// Reference times skipped because another source had no sample within the tolerance.
    pub unaligned_steps: usize,
    /// Episodes of a single state (no transition), left out.
    pub dropped_short_episodes: usize,
    /// Messages of mapped topics that did not decode and were left out (never with `strict`).
    pub undecodable_messages: usize,
}

/// How [`extract_with`] treats messages it cannot decode.
#[derive(Clone, Copy, Debug, Default)]
pub struct ExtractOptions {
    /// Fail on the first message of a mapped topic that does not decode (default: leave it
    /// out, as a missing sample, with one warning per topic).
    pub strict: bool,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ExpertStates {
    /// `topic:field[index]` per dimension.
    pub dimension_names: Vec<String>,
    pub trajectories: Vec<Trajectory>,
    pub summary: Summary,
}

/// A value an array element is selected by (`[child_frame_id=base_link]`, `[id=3]`).
#[derive(Clone, Debug)]
enum Key {
    Text(String),
    Number(f64),
}

impl Key {
    fn matches(&self, value: &Value) -> bool {
        match (self, value) {
            (Key::Text(t), Value::String(s)) => s == t,
            (Key::Number(n), v) => v.as_f64() == Some(*n),
            _ => false,
        }
    }
}

#[derive(Clone, Debug)]
enum Step {
    Field(usize),
    Index(usize),
    Slice(usize, usize),
    /// The first element of a message array whose field at `path` equals the key.
    Match {
        path: Vec<usize>,
        key: Key,
    },
    /// Element k of a primitive array, where the sibling array field (same message) holds the
    /// key at k (`position[name=shoulder_lift_joint]`).
    MatchSibling {
        sibling: usize,
        key: Key,
    },
}

/// An orientation feature of a `geometry_msgs/Quaternion`-like message (fields x, y, z, w).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Angle {
    Roll,
    Pitch,
    Yaw,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Form {
    Radians,
    Sin,
    Cos,
}

/// A field path compiled against a message type.
struct Selector {
    text: String,
    steps: Vec<Step>,
    dims: usize,
    /// `yaw(...)` and the like: the path selects a quaternion, the state is this angle.
    angle: Option<(Angle, Form, [usize; 4])>,
}

/// `[i]`, `[a:b]` (`None` end: open), or `[field=value]`.
#[derive(Clone, Debug)]
enum Subscript {
    Index(usize),
    Slice(usize, Option<usize>),
    Match(String, String),
}

/// Split at `sep` outside brackets, parentheses and quotes.
pub(crate) fn split_outside(text: &str, sep: char) -> Vec<&str> {
    let mut out = Vec::new();
    let mut depth = 0i32;
    let mut quote: Option<char> = None;
    let mut start = 0;
    for (i, c) in text.char_indices() {
        match (quote, c) {
            (Some(q), c) if c == q => quote = None,
            (Some(_), _) => {}
            (None, '"' | '\'') => quote = Some(c),
            (None, '[' | '(') => depth += 1,
            (None, ']' | ')') => depth -= 1,
            (None, c) if c == sep && depth == 0 => {
                out.push(&text[start..i]);
                start = i + c.len_utf8();
            }
            _ => {}
        }
    }
    out.push(&text[start..]);
    out
}

fn parse_path(path: &str) -> Result<Vec<(String, Option<Subscript>)>, String> {
    let mut out = Vec::new();
    for part in split_outside(path, '.') {
        let part = part.trim();
        let (name, index) = match part.find('[') {
            Some(open) => {
                let inner = part[open + 1..]
                    .strip_suffix(']')
                    .ok_or_else(|| format!("unclosed `[` in `{part}`"))?;
                let number = |s: &str| -> Result<usize, String> {
                    s.trim().parse().map_err(|_| format!("bad index `{s}`"))
                };
                let index = if let Some((key, value)) = inner.split_once('=') {
                    let value = value.trim();
                    let value = value
                        .strip_prefix('"')
                        .and_then(|v| v.strip_suffix('"'))
                        .or_else(|| value.strip_prefix('\'').and_then(|v| v.strip_suffix('\'')))
                        .unwrap_or(value);
                    if key.trim().is_empty() {
                        return Err(format!("empty field name before `=` in `{part}`"));
                    }
                    Subscript::Match(key.trim().to_string(), value.to_string())
                } else if let Some((a, b)) = inner.split_once(':') {
                    let a = if a.trim().is_empty() { 0 } else { number(a)? };
                    let b = if b.trim().is_empty() {
                        None
                    } else {
                        Some(number(b)?)
                    };
                    Subscript::Slice(a, b)
                } else {
                    Subscript::Index(number(inner)?)
                };
                (&part[..open], Some(index))
            }
            None => (part, None),
        };
        if name.is_empty() {
            return Err(format!("empty field name in `{path}`"));
        }
        out.push((name.to_string(), Some(index).flatten()));
    }
    Ok(out)
}

fn is_numeric(base: &BaseType) -> bool {
    matches!(base, BaseType::Primitive(_))
}

fn no_field(current: &MessageType, name: &str) -> String {
    let names: Vec<&str> = current.fields.iter().map(|f| f.name.as_str()).collect();
    format!(
        "field `{name}` does not exist in {} (fields: {})",
        current.name,
        names.join(", ")
    )
}

/// A key for `[field=value]`, typed by the field it compares with.
fn key_for(base: &BaseType, value: &str, name: &str) -> Result<Key, String> {
    match base {
        BaseType::String { .. } | BaseType::WString { .. } => Ok(Key::Text(value.to_string())),
        BaseType::Primitive(_) => value
            .parse()
            .map(Key::Number)
            .map_err(|_| format!("`{name}` is a number: `{value}` is not")),
        BaseType::Message(m) => Err(format!(
            "`{name}` is a message ({}): select by a string or number field",
            m.name
        )),
    }
}

/// `yaw(...)`, `cos_roll(...)`: the function and the path inside.
fn parse_angle(path: &str) -> Result<Option<(Angle, Form, &str)>, String> {
    let Some(open) = path.find('(') else {
        return Ok(None);
    };
    let name = path[..open].trim();
    let inner = path[open + 1..]
        .trim_end()
        .strip_suffix(')')
        .ok_or_else(|| format!("unclosed `(` in `{path}`"))?;
    let (form, angle) = match name.split_once('_') {
        Some(("sin", a)) => (Form::Sin, a),
        Some(("cos", a)) => (Form::Cos, a),
        _ => (Form::Radians, name),
    };
    let angle = match angle {
        "roll" => Angle::Roll,
        "pitch" => Angle::Pitch,
        "yaw" => Angle::Yaw,
        _ => {
            return Err(format!(
                "unknown function `{name}` (roll, pitch, yaw and their sin_/cos_ forms)"
            ))
        }
    };
    Ok(Some((angle, form, inner.trim())))
}

impl Selector {
    /// Compile `path` against `ty`; `first` (the topic's first message) resolves open slices
    /// of sequences (`position[2:]`).
    fn compile(ty: &Arc<MessageType>, path: &str, first: Option<&Message>) -> Result<Self, String> {
        let (angle, inner) = match parse_angle(path)? {
            Some((a, f, inner)) => (Some((a, f)), inner),
            None => (None, path),
        };
        let mut current = ty.clone();
        let mut steps = Vec::new();
        let parts = parse_path(inner)?;
        let mut dims = 1;
        let mut quaternion = None;
        for (i, (name, index)) in parts.iter().enumerate() {
            let last = i + 1 == parts.len();
            let fi = current
                .field_index(name)
                .ok_or_else(|| no_field(&current, name))?;
            let field = &current.fields[fi];
            steps.push(Step::Field(fi));
            let fixed_len = match field.cardinality {
                Cardinality::Fixed(n) => Some(n),
                _ => None,
            };
            match (field.cardinality, index) {
                (Cardinality::Single, Some(_)) => return Err(format!("`{name}` is not an array")),
                (Cardinality::Single, None) => {}
                (_, Some(Subscript::Index(a))) => {
                    if let Some(n) = fixed_len {
                        if *a >= n {
                            return Err(format!(
                                "index {a} out of range: `{name}` has {n} elements"
                            ));
                        }
                    }
                    steps.push(Step::Index(*a));
                }
                (_, Some(Subscript::Match(key_path, value))) => match &field.base {
                    BaseType::Message(element) => {
                        let mut path = Vec::new();
                        let mut ty = element.clone();
                        let keys = parse_path(key_path)?;
                        for (k, (key_name, sub)) in keys.iter().enumerate() {
                            let ki = ty
                                .field_index(key_name)
                                .ok_or_else(|| no_field(&ty, key_name))?;
                            let key_field = &ty.fields[ki];
                            if sub.is_some() || key_field.cardinality != Cardinality::Single {
                                return Err(format!(
                                    "`{key_path}`: select by a single field, not an array"
                                ));
                            }
                            path.push(ki);
                            if k + 1 == keys.len() {
                                let key = key_for(&key_field.base, value, key_path)?;
                                steps.push(Step::Match {
                                    path: std::mem::take(&mut path),
                                    key,
                                });
                            } else if let BaseType::Message(m) = &key_field.base {
                                ty = m.clone();
                            } else {
                                return Err(format!("`{key_name}` has no fields"));
                            }
                        }
                    }
                    _ => {
                        let si = current.field_index(key_path).ok_or_else(|| {
                            format!(
                                "`{name}[{key_path}={value}]`: {}",
                                no_field(&current, key_path)
                            )
                        })?;
                        let sibling = &current.fields[si];
                        if sibling.cardinality == Cardinality::Single {
                            return Err(format!(
                                "`{name}[{key_path}={value}]`: `{key_path}` is not an array"
                            ));
                        }
                        let key = key_for(&sibling.base, value, key_path)?;
                        steps.push(Step::MatchSibling { sibling: si, key });
                    }
                },
                (_, Some(Subscript::Slice(a, b))) => {
                    if !last {
                        return Err(format!("a slice must end the path (`{name}[{a}:]`)"));
                    }
                    let b = match (b, fixed_len) {
                        (Some(b), _) => *b,
                        (None, Some(n)) => n,
                        (None, None) => {
                            // An open slice of a sequence: as long as in the first message.
                            let message = first.ok_or_else(|| {
                                format!("`{name}[{a}:]` is a sequence and the topic has no message to size it by")
                            })?;
                            array_len(&steps, message).ok_or_else(|| {
                                format!("`{name}[{a}:]`: the first message has no such array")
                            })?
                        }
                    };
                    if b <= *a {
                        return Err(format!("empty slice [{a}:{b}] of `{name}`"));
                    }
                    if let Some(n) = fixed_len {
                        if b > n {
                            return Err(format!(
                                "slice [{a}:{b}] out of range: `{name}` has {n} elements"
                            ));
                        }
                    }
                    steps.push(Step::Slice(*a, b));
                    dims = b - a;
                }
                (_, None) => {
                    if !last {
                        return Err(format!("`{name}` is an array: index it before `.`"));
                    }
                    let n = fixed_len.ok_or_else(|| {
                        format!("`{name}` is a sequence: select elements, e.g. {name}[0:6] or {name}[0:]")
                    })?;
                    steps.push(Step::Slice(0, n));
                    dims = n;
                }
            }
            match &field.base {
                BaseType::Message(m) if !last => current = m.clone(),
                BaseType::Message(m) if angle.is_some() => {
                    if matches!(steps.last(), Some(Step::Slice(..))) {
                        return Err(format!("`{path}`: one quaternion, not a slice"));
                    }
                    let at = |n: &str| {
                        m.field_index(n).filter(|i| {
                            let f = &m.fields[*i];
                            f.cardinality == Cardinality::Single && is_numeric(&f.base)
                        })
                    };
                    match (at("x"), at("y"), at("z"), at("w")) {
                        (Some(x), Some(y), Some(z), Some(w)) => quaternion = Some([x, y, z, w]),
                        _ => {
                            return Err(format!(
                                "`{inner}` is a {}, not a quaternion (numbers x, y, z, w)",
                                m.name
                            ))
                        }
                    }
                }
                BaseType::Message(m) => {
                    return Err(format!(
                        "`{name}` is a message ({}): select a numeric field in it, or an angle: yaw({path})",
                        m.name
                    ))
                }
                _ if !last => {
                    return Err(format!("`{name}` ({}) has no fields", field.type_text()))
                }
                _ if angle.is_some() => {
                    return Err(format!("`{inner}` is a number, not a quaternion"))
                }
                base if !is_numeric(base) => {
                    return Err(format!("`{name}` is a {}, not a number", field.type_text()))
                }
                _ => {}
            }
        }
        Ok(Self {
            text: path.to_string(),
            steps,
            dims,
            angle: angle.zip(quaternion).map(|((a, f), q)| (a, f, q)),
        })
    }

    /// Append this selector's values; `Ok(false)` when the message has no element matching a
    /// `[field=value]` (no sample of this source in that message).
    fn extract(&self, message: &Message, out: &mut Vec<f64>) -> Result<bool, String> {
        let mut msg = message;
        let mut i = 0;
        loop {
            let Some(Step::Field(fi)) = self.steps.get(i) else {
                return Ok(true);
            };
            let value = &msg.fields[*fi];
            i += 1;
            let element = match (value, self.steps.get(i)) {
                (Value::Message(m), None) => return self.leaf_message(m, out),
                (Value::Message(m), Some(Step::Field(_))) => {
                    msg = m;
                    continue;
                }
                (v, None) => {
                    out.push(
                        v.as_f64()
                            .ok_or_else(|| format!("value of kind {} is not a number", v.kind()))?,
                    );
                    return Ok(true);
                }
                (Value::Array(a), Some(Step::Slice(lo, hi))) => {
                    if *hi > a.len() {
                        return Err(format!(
                            "slice [{lo}:{hi}] out of range: the array has {} elements",
                            a.len()
                        ));
                    }
                    out.extend(
                        (*lo..*hi).map(|k| a.get(k).and_then(|v| v.as_f64()).unwrap_or(f64::NAN)),
                    );
                    return Ok(true);
                }
                (Value::Array(a), Some(Step::Index(ix))) => {
                    if *ix >= a.len() {
                        return Err(format!(
                            "index {ix} out of range: the array has {} elements",
                            a.len()
                        ));
                    }
                    *ix
                }
                (Value::Array(Array::Message(items)), Some(Step::Match { path, key })) => {
                    let found = items.iter().position(|item| {
                        let mut m = item;
                        for (k, fi) in path.iter().enumerate() {
                            match &m.fields[*fi] {
                                Value::Message(inner) if k + 1 < path.len() => m = inner,
                                v if k + 1 == path.len() => return key.matches(v),
                                _ => return false,
                            }
                        }
                        false
                    });
                    match found {
                        Some(k) => k,
                        None => return Ok(false),
                    }
                }
                (Value::Array(a), Some(Step::MatchSibling { sibling, key })) => {
                    let Value::Array(names) = &msg.fields[*sibling] else {
                        return Ok(false);
                    };
                    let found =
                        (0..names.len()).find(|k| names.get(*k).is_some_and(|v| key.matches(&v)));
                    match found {
                        Some(k) if k < a.len() => k,
                        Some(k) => {
                            return Err(format!(
                                "element {k} selected by its key, but the array has {} elements",
                                a.len()
                            ))
                        }
                        None => return Ok(false),
                    }
                }
                (v, _) => return Err(format!("value of kind {} does not fit the path", v.kind())),
            };
            i += 1;
            let Value::Array(a) = value else {
                unreachable!("matched arrays above")
            };
            match a {
                Array::Message(items) => {
                    let m = &items[element];
                    if i == self.steps.len() {
                        return self.leaf_message(m, out);
                    }
                    msg = m;
                }
                _ => {
                    out.push(a.get(element).and_then(|v| v.as_f64()).unwrap_or(f64::NAN));
                    return Ok(true);
                }
            }
        }
    }

    /// A message at the end of the path: an angle of a quaternion.
    fn leaf_message(&self, m: &Message, out: &mut Vec<f64>) -> Result<bool, String> {
        let Some((angle, form, [x, y, z, w])) = self.angle else {
            return Err(format!("`{}` selects a message, not a number", self.text));
        };
        let get = |i: usize| m.fields[i].as_f64().unwrap_or(f64::NAN);
        let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            get(w),
            get(x),
            get(y),
            get(z),
        ));
        let (roll, pitch, yaw) = q.euler_angles();
        let radians = match angle {
            Angle::Roll => roll,
            Angle::Pitch => pitch,
            Angle::Yaw => yaw,
        };
        out.push(match form {
            Form::Radians => radians,
            Form::Sin => radians.sin(),
            Form::Cos => radians.cos(),
        });
        Ok(true)
    }
}

/// The length of the array that `steps` (ending at its field) reach in `message`.
fn array_len(steps: &[Step], message: &Message) -> Option<usize> {
    let mut msg = message;
    let mut i = 0;
    while let Some(Step::Field(fi)) = steps.get(i) {
        let value = &msg.fields[*fi];
        i += 1;
        match (value, steps.get(i)) {
            (Value::Array(a), None) => return Some(a.len()),
            (Value::Message(m), Some(Step::Field(_))) => msg = m,
            (Value::Array(Array::Message(items)), Some(Step::Index(ix))) => {
                msg = items.get(*ix)?;
                i += 1;
            }
            (Value::Array(Array::Message(items)), Some(Step::Match { path, key })) => {
                msg = items.iter().find(|item| {
                    let mut m = *item;
                    for (k, fi) in path.iter().enumerate() {
                        match &m.fields[*fi] {
                            Value::Message(inner) if k + 1 < path.len() => m = inner,
                            v if k + 1 == path.len() => return key.matches(v),
                            _ => return false,
                        }
                    }
                    false
                })?;
                i += 1;
            }
            _ => return None,
        }
    }
    None
}

fn per_dimension(
    spec: &Option<PerDimension>,
    dims: usize,
    default: f64,
    what: &str,
    topic: &str,
) -> Result<Vec<f64>, String> {
    match spec {
        None => Ok(vec![default; dims]),
        Some(PerDimension::One(x)) => Ok(vec![*x; dims]),
        Some(PerDimension::Each(v)) if v.len() == dims => Ok(v.clone()),
        Some(PerDimension::Each(v)) => Err(format!(
            "topic {topic}: {what} has {} values, the topic's fields give {dims} dimensions",
            v.len()
        )),
    }
}

/// Index of the sample to use at time `t`, by `method` within `tolerance_ns`.
fn align(times: &[u64], t: u64, method: AlignMethod, tolerance_ns: u64) -> Option<usize> {
    let after = times.partition_point(|x| *x <= t);
    let previous = after.checked_sub(1);
    let candidate = match method {
        AlignMethod::Previous => previous,
        AlignMethod::Nearest => {
            let next = (after < times.len()).then_some(after);
            match (previous, next) {
                (Some(p), Some(n)) => Some(if t - times[p] <= times[n] - t { p } else { n }),
                (p, n) => p.or(n),
            }
        }
    }?;
    (times[candidate].abs_diff(t) <= tolerance_ns).then_some(candidate)
}

/// A source's selectors compiled against its topic's type, with its scaling.
struct Compiled {
    selectors: Vec<Selector>,
    scale: Vec<f64>,
    offset: Vec<f64>,
    names: Vec<String>,
}

/// One `[[state]]` source (or the `[episodes] field`): its fields and the samples seen so far.
struct Slot {
    topic: String,
    fields: Vec<String>,
    scale: Option<PerDimension>,
    offset: Option<PerDimension>,
    compiled: Option<Compiled>,
    /// Sorted sample times and their values (raw, before scale and offset).
    times: Vec<u64>,
    values: Vec<Vec<f64>>,
    /// Whether any message had the element each selector selects.
    matched: Vec<bool>,
}

impl Slot {
    fn new(
        topic: &str,
        fields: &[String],
        scale: Option<PerDimension>,
        offset: Option<PerDimension>,
    ) -> Self {
        Self {
            topic: topic.to_string(),
            fields: fields.to_vec(),
            scale,
            offset,
            compiled: None,
            times: Vec::new(),
            values: Vec::new(),
            matched: vec![false; fields.len()],
        }
    }

    fn push(&mut self, t: u64, row: Vec<f64>) {
        let at = self.times.partition_point(|x| *x <= t);
        self.times.insert(at, t);
        self.values.insert(at, row);
    }

    /// Forgets samples no reference time from `cutoff_ns` on can use: keeps the last one before it
    /// (a `previous` sample, or the episode field's latest value).
    fn trim(&mut self, cutoff_ns: u64) {
        let keep_from = self
            .times
            .partition_point(|x| *x < cutoff_ns)
            .saturating_sub(1);
        if keep_from > 0 {
            self.times.drain(..keep_from);
            self.values.drain(..keep_from);
        }
    }
}

/// How one message of a mapped topic fits the mapping, for a caller that counts bad samples.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Fit {
    /// It gave a sample of every source on its topic (or the topic is only a reference or
    /// boundary topic).
    Sample,
    /// It has none of the elements a source selects (a `/tf` message about other frames): no
    /// sample of that source, as expected of such topics.
    NoSample,
    /// It has some of a source's selected elements but not this field's (a `JointState` without
    /// one of the named joints): no sample, and a malformed message for a live input.
    Partial { field: String },
}

/// The expert-state assembly of a mapping file, shared by bags ([`extract_with`]) and live
/// topics: each mapped topic's type is compiled once ([`Assembler::compile`]), its decoded
/// messages are added with their log (reception) times in time order per topic
/// ([`Assembler::add_message`]), and [`Assembler::advance`] turns every reference time up to a
/// watermark into states: aligned to the other sources, scaled, split into episodes.
/// [`Assembler::finish`] closes the last episode.
///
/// A reference time `t` is assembled once the watermark passed `t + tolerance_s` (samples of
/// the other sources within the tolerance after it can still arrive before); a live caller
/// passes the time up to which it has received everything. An episode then ends, as in a bag,
/// at a skipped step, a reference gap over `gap_s`, a change of the episode field, a message on
/// the episode topic, or after `[episodes] states` states; and, since a live episode would
/// otherwise wait for its next reference time forever, also once the watermark is more than
/// `gap_s` past the last state and no reference time is pending.
pub struct Assembler {
    reference: String,
    /// Index of the state source whose samples are the reference times, if any.
    reference_source: Option<usize>,
    method: AlignMethod,
    tolerance_ns: u64,
    gap_ns: Option<u64>,
    max_states: Option<usize>,
    sources: Vec<Slot>,
    boundary_field: Option<Slot>,
    boundary_topic: Option<String>,
    /// Reference times not yet assembled, in order.
    pending: std::collections::VecDeque<u64>,
    /// Times of episode-topic messages not yet passed.
    boundaries: std::collections::VecDeque<u64>,
    current: Trajectory,
    previous_time: Option<u64>,
    previous_marker: Option<Vec<f64>>,
    unaligned: usize,
    dropped_short: usize,
}

fn empty_trajectory() -> Trajectory {
    Trajectory {
        log_times_ns: Vec::new(),
        states: Vec::new(),
    }
}

impl Assembler {
    pub fn new(mapping: &Mapping) -> Self {
        let reference = mapping
            .alignment
            .reference
            .clone()
            .unwrap_or_else(|| mapping.state[0].topic.clone());
        let sources: Vec<Slot> = mapping
            .state
            .iter()
            .map(|s| Slot::new(&s.topic, &s.fields, s.scale.clone(), s.offset.clone()))
            .collect();
        Self {
            reference_source: sources.iter().position(|s| s.topic == reference),
            reference,
            method: mapping.alignment.method,
            tolerance_ns: (mapping.alignment.tolerance_s.max(0.0) * 1e9) as u64,
            gap_ns: mapping.episodes.gap_s.map(|g| (g * 1e9) as u64),
            max_states: mapping.episodes.states,
            sources,
            boundary_field: mapping
                .episodes
                .field
                .as_ref()
                .map(|f| Slot::new(&f.topic, std::slice::from_ref(&f.field), None, None)),
            boundary_topic: mapping.episodes.topic.clone(),
            pending: Default::default(),
            boundaries: Default::default(),
            current: empty_trajectory(),
            previous_time: None,
            previous_marker: None,
            unaligned: 0,
            dropped_short: 0,
        }
    }

    /// Every topic the mapping reads, each once: the sources' in order, then the reference,
    /// the episode field's and the episode topic.
    pub fn topics(&self) -> Vec<String> {
        let mut topics: Vec<String> = Vec::new();
        let all = self
            .sources
            .iter()
            .map(|s| &s.topic)
            .chain(std::iter::once(&self.reference))
            .chain(self.boundary_field.iter().map(|s| &s.topic))
            .chain(self.boundary_topic.as_ref());
        for topic in all {
            if !topics.contains(topic) {
                topics.push(topic.clone());
            }
        }
        topics
    }

    fn slots_mut(&mut self) -> impl Iterator<Item = &mut Slot> {
        self.sources.iter_mut().chain(self.boundary_field.as_mut())
    }

    /// Compiles the fields read from `topic` against its type; `first` (a message of it)
    /// sizes open slices of sequences (`position[2:]`). Errors name the mapping file, topic and
    /// field.
    pub fn compile(
        &mut self,
        topic: &str,
        ty: &Arc<MessageType>,
        first: Option<&Message>,
        map_path: &Path,
    ) -> Result<(), StatesError> {
        let err = |reason: String| StatesError::Mapping {
            path: map_path.to_path_buf(),
            reason,
        };
        for slot in self.slots_mut().filter(|s| s.topic == topic) {
            let selectors = slot
                .fields
                .iter()
                .map(|f| {
                    Selector::compile(ty, f, first)
                        .map_err(|r| err(format!("topic {topic}, field `{f}`: {r}")))
                })
                .collect::<Result<Vec<_>, _>>()?;
            let dims: usize = selectors.iter().map(|s| s.dims).sum();
            let mut names = Vec::new();
            for s in &selectors {
                if s.dims == 1 {
                    names.push(format!("{topic}:{}", s.text));
                } else {
                    let base = s.text.split('[').next().unwrap_or(&s.text).to_string();
                    let lo = match s.steps.last() {
                        Some(Step::Slice(lo, _)) => *lo,
                        _ => 0,
                    };
                    names.extend((0..s.dims).map(|k| format!("{topic}:{base}[{}]", lo + k)));
                }
            }
            let scale = per_dimension(&slot.scale, dims, 1.0, "scale", topic).map_err(err)?;
            let offset = per_dimension(&slot.offset, dims, 0.0, "offset", topic).map_err(err)?;
            slot.compiled = Some(Compiled {
                selectors,
                scale,
                offset,
                names,
            });
        }
        Ok(())
    }

    /// Whether every field read from `topic` is compiled.
    pub fn is_compiled(&self, topic: &str) -> bool {
        self.sources
            .iter()
            .chain(self.boundary_field.as_ref())
            .filter(|s| s.topic == topic)
            .all(|s| s.compiled.is_some())
    }

    /// `topic:field[index]` per dimension, once every source is compiled.
    pub fn dimension_names(&self) -> Option<Vec<String>> {
        let mut names = Vec::new();
        for slot in &self.sources {
            names.extend(slot.compiled.as_ref()?.names.iter().cloned());
        }
        Some(names)
    }

    /// Adds a decoded message of `topic` received at `log_time_ns` (compile the topic first).
    /// A message whose values do not fit the path (an index past a sequence's end, a selected
    /// name without its value) is an error naming topic, field and time, and leaves nothing
    /// behind.
    pub fn add_message(
        &mut self,
        topic: &str,
        log_time_ns: u64,
        message: &Message,
    ) -> Result<Fit, StatesError> {
        let mut rows = Vec::new();
        let mut fit = Fit::Sample;
        let reference_source = self.reference_source;
        let mut reference_complete = reference_source.is_none();
        for (index, slot) in self
            .sources
            .iter()
            .enumerate()
            .map(|(i, s)| (Some(i), s))
            .chain(self.boundary_field.iter().map(|s| (None, s)))
        {
            if slot.topic != topic {
                continue;
            }
            let Some(compiled) = &slot.compiled else {
                return Err(StatesError::Field {
                    topic: topic.to_string(),
                    field: slot.fields.join(", "),
                    log_time_ns,
                    reason: "the topic's type is not compiled yet".to_string(),
                });
            };
            let mut row = Vec::new();
            let mut found = Vec::with_capacity(compiled.selectors.len());
            for s in &compiled.selectors {
                found.push(
                    s.extract(message, &mut row)
                        .map_err(|reason| StatesError::Field {
                            topic: topic.to_string(),
                            field: s.text.clone(),
                            log_time_ns,
                            reason,
                        })?,
                );
            }
            let complete = found.iter().all(|f| *f);
            if !complete && fit == Fit::Sample {
                fit = match found.iter().position(|f| *f) {
                    Some(_) => Fit::Partial {
                        field: compiled.selectors[found.iter().position(|f| !f).unwrap_or(0)]
                            .text
                            .clone(),
                    },
                    None => Fit::NoSample,
                };
            }
            if index.is_some() && index == reference_source {
                reference_complete = complete;
            }
            rows.push((index, found, complete.then_some(row)));
        }
        // Everything fitted: keep the samples.
        let mut slot_rows = rows.into_iter();
        for (index, slot) in self
            .sources
            .iter_mut()
            .enumerate()
            .map(|(i, s)| (Some(i), s))
            .chain(self.boundary_field.iter_mut().map(|s| (None, s)))
        {
            if slot.topic != topic {
                continue;
            }
            let Some((_, found, row)) = slot_rows.next() else {
                break;
            };
            debug_assert!(index.is_some() || slot.fields.len() == found.len());
            for (m, f) in slot.matched.iter_mut().zip(found) {
                *m |= f;
            }
            // A message without the selected element is no sample of this source.
            if let Some(row) = row {
                slot.push(log_time_ns, row);
            }
        }
        if topic == self.reference && reference_complete {
            let at = self.pending.partition_point(|x| *x <= log_time_ns);
            self.pending.insert(at, log_time_ns);
        }
        if self.boundary_topic.as_deref() == Some(topic) {
            let at = self.boundaries.partition_point(|x| *x <= log_time_ns);
            self.boundaries.insert(at, log_time_ns);
        }
        Ok(fit)
    }

    /// An error when no message of `topic` so far had some field's selected element (a bag's
    /// mapping that selects nothing).
    pub fn check_matched(&self, topic: &str, map_path: &Path) -> Result<(), StatesError> {
        for slot in self
            .sources
            .iter()
            .chain(self.boundary_field.as_ref())
            .filter(|s| s.topic == topic)
        {
            if let Some(k) = slot.matched.iter().position(|m| !m) {
                return Err(StatesError::Mapping {
                    path: map_path.to_path_buf(),
                    reason: format!(
                        "topic {topic}, field `{}`: no message of the topic has the selected element",
                        slot.fields[k]
                    ),
                });
            }
        }
        Ok(())
    }

    fn split(&mut self, out: &mut Vec<Trajectory>) {
        if self.current.states.is_empty() {
            return;
        }
        let trajectory = std::mem::replace(&mut self.current, empty_trajectory());
        if trajectory.states.len() >= 2 {
            out.push(trajectory);
        } else {
            self.dropped_short += 1;
        }
    }

    /// Assembles every pending reference time `t` with `t + tolerance_s <= watermark_ns` and
    /// returns the episodes that ended (two states or more; single states are counted in
    /// [`Assembler::dropped_short_episodes`]). `u64::MAX` assembles everything added.
    pub fn advance(&mut self, watermark_ns: u64) -> Vec<Trajectory> {
        let mut out = Vec::new();
        while let Some(&t) = self.pending.front() {
            if t.saturating_add(self.tolerance_ns) > watermark_ns {
                break;
            }
            self.pending.pop_front();
            self.assemble(t, &mut out);
        }
        // Live: no reference time is pending and the next can only come after the watermark,
        // further than gap_s from the last state: that episode has ended.
        if let (Some(gap), Some(p), true) =
            (self.gap_ns, self.previous_time, self.pending.is_empty())
        {
            if watermark_ns.saturating_sub(p) > gap {
                self.split(&mut out);
            }
        }
        let cutoff = self
            .pending
            .front()
            .copied()
            .unwrap_or(watermark_ns)
            .saturating_sub(self.tolerance_ns);
        for slot in self.slots_mut() {
            slot.trim(cutoff);
        }
        out
    }

    fn assemble(&mut self, t: u64, out: &mut Vec<Trajectory>) {
        let mut state = Vec::new();
        for slot in &self.sources {
            let is_reference = slot.topic == self.reference;
            let method = if is_reference {
                AlignMethod::Previous
            } else {
                self.method
            };
            let tolerance = if is_reference { 0 } else { self.tolerance_ns };
            let compiled = slot.compiled.as_ref();
            match (align(&slot.times, t, method, tolerance), compiled) {
                (Some(i), Some(c)) => state.extend(
                    slot.values[i]
                        .iter()
                        .zip(&c.scale)
                        .zip(&c.offset)
                        .map(|((v, s), o)| v * s + o),
                ),
                _ => {
                    self.unaligned += 1;
                    self.split(out);
                    return;
                }
            }
        }
        let mut new_episode = false;
        if let (Some(gap), Some(p)) = (self.gap_ns, self.previous_time) {
            new_episode |= t.saturating_sub(p) > gap;
        }
        if let Some(slot) = &self.boundary_field {
            let marker = align(&slot.times, t, AlignMethod::Previous, u64::MAX)
                .map(|i| slot.values[i].clone());
            if self.previous_marker.is_some() && marker != self.previous_marker {
                new_episode = true;
            }
            self.previous_marker = marker;
        }
        while let Some(&b) = self.boundaries.front() {
            if b > t {
                break;
            }
            if self.previous_time.is_some_and(|p| b > p) {
                new_episode = true;
            }
            self.boundaries.pop_front();
        }
        if new_episode {
            self.split(out);
        }
        self.previous_time = Some(t);
        self.current.log_times_ns.push(t);
        self.current.states.push(state);
        if self
            .max_states
            .is_some_and(|n| self.current.states.len() >= n)
        {
            self.split(out);
        }
    }

    /// Ends the current episode (a bag's end) and returns it if it has two states or more.
    pub fn finish(&mut self) -> Vec<Trajectory> {
        let mut out = Vec::new();
        self.split(&mut out);
        out
    }

    /// States of the episode still open.
    pub fn open_states(&self) -> usize {
        self.current.states.len()
    }

    /// Reference times skipped because another source had no sample within the tolerance.
    pub fn unaligned_steps(&self) -> usize {
        self.unaligned
    }

    /// Episodes of a single state, left out.
    pub fn dropped_short_episodes(&self) -> usize {
        self.dropped_short
    }
}

/// Extract expert states from a bag as `mapping` says (`map_path` names the mapping in errors),
/// leaving out messages that do not decode.
pub fn extract(bag: &Bag, mapping: &Mapping, map_path: &Path) -> Result<ExpertStates, StatesError> {
    extract_with(bag, mapping, map_path, &ExtractOptions::default())
}

/// [`extract`] with options.
pub fn extract_with(
    bag: &Bag,
    mapping: &Mapping,
    map_path: &Path,
    options: &ExtractOptions,
) -> Result<ExpertStates, StatesError> {
    let mut undecodable = 0;
    let mut assembler = Assembler::new(mapping);
    for topic in assembler.topics() {
        let index = bag
            .topics()
            .iter()
            .position(|t| t.name == topic)
            .ok_or_else(|| StatesError::Mapping {
                path: map_path.to_path_buf(),
                reason: format!("topic {topic} is not in the bag {}", bag.path().display()),
            })?;
        let ty = bag.message_type(index)?.ty;
        // The first message that decodes sizes open slices of sequences (`position[2:]`).
        let first = bag
            .messages(&MessageFilter::topics([topic.as_str()]))
            .find_map(|m| cdr::decode(&ty, m.data).ok());
        assembler.compile(&topic, &ty, first.as_ref(), map_path)?;
        let mut msg = Message::unfilled(&ty);
        let mut first_error = None;
        let mut decoded = 0usize;
        let mut topic_undecodable = 0usize;
        for m in bag.messages(&MessageFilter::topics([topic.as_str()])) {
            if let Err(source) = cdr::decode_into(&ty, m.data, &mut msg) {
                let error = BagError::Decode {
                    topic: topic.to_string(),
                    log_time_ns: m.log_time_ns,
                    source,
                };
                if options.strict {
                    return Err(error.into());
                }
                topic_undecodable += 1;
                first_error.get_or_insert(error);
                continue;
            }
            decoded += 1;
            assembler.add_message(&topic, m.log_time_ns, &msg)?;
        }
        if decoded > 0 {
            assembler.check_matched(&topic, map_path)?;
        }
        if let Some(error) = first_error {
            tracing::warn!(
                "{topic_undecodable} messages of topic {topic} did not decode and were left out; the first: {error}"
            );
        }
        undecodable += topic_undecodable;
    }
    let names = assembler.dimension_names().unwrap_or_default();
    let mut trajectories = assembler.advance(u64::MAX);
    trajectories.extend(assembler.finish());
    let dropped_short = assembler.dropped_short_episodes();
    let unaligned = assembler.unaligned_steps();

    let dims = names.len();
    let count: usize = trajectories.iter().map(|t| t.states.len()).sum();
    let mut mean = vec![0.0; dims];
    let mut sq = vec![0.0; dims];
    for s in trajectories.iter().flat_map(|t| &t.states) {
        for k in 0..dims {
            mean[k] += s[k];
        }
    }
    mean.iter_mut().for_each(|m| *m /= count.max(1) as f64);
    for s in trajectories.iter().flat_map(|t| &t.states) {
        for k in 0..dims {
            sq[k] += (s[k] - mean[k]).powi(2);
        }
    }
    let std = sq
        .iter()
        .map(|v| (v / count.max(1) as f64).sqrt())
        .collect();
    let summary = Summary {
        episodes: trajectories.len(),
        states_per_episode: trajectories.iter().map(|t| t.states.len()).collect(),
        transitions: trajectories.iter().map(|t| t.states.len() - 1).sum(),
        mean,
        std,
        unaligned_steps: unaligned,
        dropped_short_episodes: dropped_short,
        undecodable_messages: undecodable,
    };
    Ok(ExpertStates {
        dimension_names: names,
        trajectories,
        summary,
    })
}

/// Open a bag and a mapping file and extract the expert states.
pub fn load_expert_states(
    bag_path: impl AsRef<Path>,
    mapping_path: impl AsRef<Path>,
) -> Result<ExpertStates, StatesError> {
    load_expert_states_with(bag_path, mapping_path, &[])
}

/// [`load_expert_states`] with definitions the bag lacks looked up as `bag states --msg-path`
/// does: in `msg_paths` (share trees or package folders), then `AMENT_PREFIX_PATH`, then the
/// built-in store. A `msg_paths` entry that is not a folder is an error naming it.
pub fn load_expert_states_with(
    bag_path: impl AsRef<Path>,
    mapping_path: impl AsRef<Path>,
    msg_paths: &[PathBuf],
) -> Result<ExpertStates, StatesError> {
    let mapping = Mapping::from_file(&mapping_path)?;
    let mut bag = Bag::open(bag_path)?;
    if !msg_paths.is_empty() {
        if let Some(dir) = msg_paths.iter().find(|dir| !dir.is_dir()) {
            return Err(StatesError::Bag(BagError::io(
                dir,
                std::io::Error::new(
                    std::io::ErrorKind::NotFound,
                    "message path (--msg-path) is not a folder",
                ),
            )));
        }
        bag = bag.with_search_path(Arc::new(SearchPath::new(msg_paths)));
    }
    extract(&bag, &mapping, mapping_path.as_ref())
}
