//! Expert state extraction: a mapping file names the topics and fields that form the state
//! vector; messages are decoded, aligned in time to a reference topic, split into episodes,
//! scaled, and returned as trajectories of consecutive states. See bags/README.md for the file.

use std::path::Path;
use std::sync::Arc;

use serde::Deserialize;

use crate::bag::{Bag, MessageFilter};
use crate::cdr;
use crate::error::BagError;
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
                    Fields::Text(text) => text
                        .split(',')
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
        let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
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

#[derive(Clone, Copy, Debug)]
enum Step {
    Field(usize),
    Index(usize),
    Slice(usize, usize),
}

/// A field path compiled against a message type.
struct Selector {
    text: String,
    steps: Vec<Step>,
    dims: usize,
}

/// `[i]` is `(i, None)`; `[a:b]` is `(a, Some(b))` with `usize::MAX` for an open end.
type Subscript = Option<(usize, Option<usize>)>;

fn parse_path(path: &str) -> Result<Vec<(String, Subscript)>, String> {
    let mut out = Vec::new();
    for part in path.split('.') {
        let (name, index) = match part.find('[') {
            Some(open) => {
                let inner = part[open + 1..]
                    .strip_suffix(']')
                    .ok_or_else(|| format!("unclosed `[` in `{part}`"))?;
                let index = match inner.split_once(':') {
                    Some((a, b)) => {
                        let a = if a.is_empty() {
                            0
                        } else {
                            a.parse().map_err(|_| format!("bad index `{a}`"))?
                        };
                        let b = if b.is_empty() {
                            None
                        } else {
                            Some(b.parse().map_err(|_| format!("bad index `{b}`"))?)
                        };
                        (a, Some(b.unwrap_or(usize::MAX)))
                    }
                    None => (
                        inner.parse().map_err(|_| format!("bad index `{inner}`"))?,
                        None,
                    ),
                };
                (&part[..open], Some(index))
            }
            None => (part, None),
        };
        if name.is_empty() {
            return Err(format!("empty field name in `{path}`"));
        }
        out.push((name.to_string(), index));
    }
    Ok(out)
}

fn is_numeric(base: &BaseType) -> bool {
    matches!(base, BaseType::Primitive(_))
}

impl Selector {
    fn compile(ty: &Arc<MessageType>, path: &str) -> Result<Self, String> {
        let mut current = ty.clone();
        let mut steps = Vec::new();
        let parts = parse_path(path)?;
        let mut dims = 1;
        for (i, (name, index)) in parts.iter().enumerate() {
            let last = i + 1 == parts.len();
            let fi = current.field_index(name).ok_or_else(|| {
                let names: Vec<&str> = current.fields.iter().map(|f| f.name.as_str()).collect();
                format!(
                    "field `{name}` does not exist in {} (fields: {})",
                    current.name,
                    names.join(", ")
                )
            })?;
            let field = &current.fields[fi];
            steps.push(Step::Field(fi));
            let fixed_len = match field.cardinality {
                Cardinality::Fixed(n) => Some(n),
                _ => None,
            };
            match (field.cardinality, index) {
                (Cardinality::Single, Some(_)) => return Err(format!("`{name}` is not an array")),
                (Cardinality::Single, None) => {}
                (_, Some((a, None))) => {
                    if let Some(n) = fixed_len {
                        if *a >= n {
                            return Err(format!(
                                "index {a} out of range: `{name}` has {n} elements"
                            ));
                        }
                    }
                    steps.push(Step::Index(*a));
                }
                (_, Some((a, Some(b)))) => {
                    let b = if *b == usize::MAX {
                        fixed_len.ok_or_else(|| {
                            format!("`{name}` is a sequence: give the slice end, e.g. [{a}:6]")
                        })?
                    } else {
                        *b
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
                    if !last {
                        return Err(format!("a slice must end the path (`{name}[{a}:{b}]`)"));
                    }
                    steps.push(Step::Slice(*a, b));
                    dims = b - a;
                }
                (_, None) => {
                    if !last {
                        return Err(format!("`{name}` is an array: index it before `.`"));
                    }
                    let n = fixed_len.ok_or_else(|| {
                        format!("`{name}` is a sequence: select elements, e.g. {name}[0:6]")
                    })?;
                    steps.push(Step::Slice(0, n));
                    dims = n;
                }
            }
            match &field.base {
                BaseType::Message(m) if !last => current = m.clone(),
                BaseType::Message(m) => {
                    return Err(format!(
                        "`{name}` is a message ({}): select a numeric field in it",
                        m.name
                    ))
                }
                _ if !last => {
                    return Err(format!("`{name}` ({}) has no fields", field.type_text()))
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
        })
    }

    fn extract(&self, message: &Message, out: &mut Vec<f64>) -> Result<(), String> {
        let number = |v: Option<Value>| {
            v.and_then(|v| v.as_f64())
                .expect("compiled: a numeric field")
        };
        let mut msg = message;
        let mut i = 0;
        while let Some(Step::Field(fi)) = self.steps.get(i) {
            let value = &msg.fields[*fi];
            match (value, self.steps.get(i + 1)) {
                (Value::Message(m), _) => {
                    msg = m;
                    i += 1;
                }
                (Value::Array(a), Some(Step::Index(ix))) => {
                    if *ix >= a.len() {
                        return Err(format!(
                            "index {ix} out of range: the array has {} elements",
                            a.len()
                        ));
                    }
                    if let Array::Message(items) = a {
                        msg = &items[*ix];
                        i += 2;
                    } else {
                        out.push(number(a.get(*ix)));
                        return Ok(());
                    }
                }
                (Value::Array(a), Some(Step::Slice(lo, hi))) => {
                    if *hi > a.len() {
                        return Err(format!(
                            "slice [{lo}:{hi}] out of range: the array has {} elements",
                            a.len()
                        ));
                    }
                    out.extend((*lo..*hi).map(|k| number(a.get(k))));
                    return Ok(());
                }
                (v, _) => {
                    out.push(
                        v.as_f64()
                            .ok_or_else(|| format!("value of kind {} is not a number", v.kind()))?,
                    );
                    return Ok(());
                }
            }
        }
        Ok(())
    }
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

struct Series {
    times: Vec<u64>,
    values: Vec<Vec<f64>>,
    undecodable: usize,
}

fn decode_topic(
    bag: &Bag,
    topic: &str,
    selectors: &[Selector],
    map_path: &Path,
    options: &ExtractOptions,
) -> Result<Series, StatesError> {
    let index = bag
        .topics()
        .iter()
        .position(|t| t.name == topic)
        .ok_or_else(|| StatesError::Mapping {
            path: map_path.to_path_buf(),
            reason: format!("topic {topic} is not in the bag {}", bag.path().display()),
        })?;
    let ty = bag.message_type(index)?.ty;
    let mut series = Series {
        times: Vec::new(),
        values: Vec::new(),
        undecodable: 0,
    };
    let mut msg = Message::unfilled(&ty);
    let mut first_error = None;
    for m in bag.messages(&MessageFilter::topics([topic])) {
        if let Err(source) = cdr::decode_into(&ty, m.data, &mut msg) {
            let error = BagError::Decode {
                topic: topic.to_string(),
                log_time_ns: m.log_time_ns,
                source,
            };
            if options.strict {
                return Err(error.into());
            }
            series.undecodable += 1;
            first_error.get_or_insert(error);
            continue;
        }
        let mut row = Vec::new();
        for s in selectors {
            s.extract(&msg, &mut row)
                .map_err(|reason| StatesError::Field {
                    topic: topic.to_string(),
                    field: s.text.clone(),
                    log_time_ns: m.log_time_ns,
                    reason,
                })?;
        }
        series.times.push(m.log_time_ns);
        series.values.push(row);
    }
    if let Some(error) = first_error {
        tracing::warn!(
            "{} messages of topic {topic} did not decode and were left out; the first: {error}",
            series.undecodable
        );
    }
    Ok(series)
}

fn compile(
    bag: &Bag,
    topic: &str,
    fields: &[String],
    map_path: &Path,
) -> Result<Vec<Selector>, StatesError> {
    let err = |reason: String| StatesError::Mapping {
        path: map_path.to_path_buf(),
        reason,
    };
    let index = bag
        .topics()
        .iter()
        .position(|t| t.name == topic)
        .ok_or_else(|| {
            err(format!(
                "topic {topic} is not in the bag {}",
                bag.path().display()
            ))
        })?;
    let ty = bag.message_type(index)?.ty;
    fields
        .iter()
        .map(|f| {
            Selector::compile(&ty, f).map_err(|r| err(format!("topic {topic}, field `{f}`: {r}")))
        })
        .collect()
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
    let reference = mapping
        .alignment
        .reference
        .clone()
        .unwrap_or_else(|| mapping.state[0].topic.clone());
    let tolerance_ns = (mapping.alignment.tolerance_s.max(0.0) * 1e9) as u64;
    let mut names = Vec::new();
    let mut sources = Vec::new();
    for source in &mapping.state {
        let selectors = compile(bag, &source.topic, &source.fields, map_path)?;
        let dims: usize = selectors.iter().map(|s| s.dims).sum();
        for s in &selectors {
            if s.dims == 1 {
                names.push(format!("{}:{}", source.topic, s.text));
            } else {
                let base = s.text.split('[').next().unwrap_or(&s.text).to_string();
                let lo = match s.steps.last() {
                    Some(Step::Slice(lo, _)) => *lo,
                    _ => 0,
                };
                names.extend((0..s.dims).map(|k| format!("{}:{}[{}]", source.topic, base, lo + k)));
            }
        }
        let mapping_err = |reason| StatesError::Mapping {
            path: map_path.to_path_buf(),
            reason,
        };
        let scale =
            per_dimension(&source.scale, dims, 1.0, "scale", &source.topic).map_err(mapping_err)?;
        let offset = per_dimension(&source.offset, dims, 0.0, "offset", &source.topic)
            .map_err(mapping_err)?;
        let series = decode_topic(bag, &source.topic, &selectors, map_path, options)?;
        undecodable += series.undecodable;
        sources.push((source.topic.clone(), series, scale, offset));
    }
    let reference_times: Vec<u64> =
        if let Some((_, s, _, _)) = sources.iter().find(|(t, ..)| *t == reference) {
            s.times.clone()
        } else {
            let selectors: Vec<Selector> = Vec::new();
            decode_topic(bag, &reference, &selectors, map_path, options)?.times
        };
    let boundary_field = match &mapping.episodes.field {
        Some(f) => {
            let selectors = compile(bag, &f.topic, std::slice::from_ref(&f.field), map_path)?;
            Some(decode_topic(bag, &f.topic, &selectors, map_path, options)?)
        }
        None => None,
    };
    let boundary_times: Vec<u64> = match &mapping.episodes.topic {
        Some(topic) => decode_topic(bag, topic, &[], map_path, options)?.times,
        None => Vec::new(),
    };
    let gap_ns = mapping.episodes.gap_s.map(|g| (g * 1e9) as u64);

    let mut trajectories: Vec<Trajectory> = Vec::new();
    let mut current = Trajectory {
        log_times_ns: Vec::new(),
        states: Vec::new(),
    };
    let mut unaligned = 0;
    let mut previous_time: Option<u64> = None;
    let mut previous_marker: Option<Vec<f64>> = None;
    let mut boundary_cursor = 0;
    let split = |current: &mut Trajectory, trajectories: &mut Vec<Trajectory>| {
        if !current.states.is_empty() {
            trajectories.push(std::mem::replace(
                current,
                Trajectory {
                    log_times_ns: Vec::new(),
                    states: Vec::new(),
                },
            ));
        }
    };
    'steps: for &t in &reference_times {
        let mut state = Vec::with_capacity(names.len());
        for (topic, series, scale, offset) in &sources {
            let method = if *topic == reference {
                AlignMethod::Previous
            } else {
                mapping.alignment.method
            };
            let tolerance = if *topic == reference { 0 } else { tolerance_ns };
            match align(&series.times, t, method, tolerance) {
                Some(i) => state.extend(
                    series.values[i]
                        .iter()
                        .zip(scale)
                        .zip(offset)
                        .map(|((v, s), o)| v * s + o),
                ),
                None => {
                    unaligned += 1;
                    split(&mut current, &mut trajectories);
                    continue 'steps;
                }
            }
        }
        let mut new_episode = false;
        if let (Some(gap), Some(p)) = (gap_ns, previous_time) {
            new_episode |= t - p > gap;
        }
        if let Some(series) = &boundary_field {
            let marker = align(&series.times, t, AlignMethod::Previous, u64::MAX)
                .map(|i| series.values[i].clone());
            if previous_marker.is_some() && marker != previous_marker {
                new_episode = true;
            }
            previous_marker = marker;
        }
        while boundary_cursor < boundary_times.len() && boundary_times[boundary_cursor] <= t {
            if previous_time.is_some_and(|p| boundary_times[boundary_cursor] > p) {
                new_episode = true;
            }
            boundary_cursor += 1;
        }
        if new_episode {
            split(&mut current, &mut trajectories);
        }
        previous_time = Some(t);
        current.log_times_ns.push(t);
        current.states.push(state);
    }
    split(&mut current, &mut trajectories);
    let before = trajectories.len();
    trajectories.retain(|tr| tr.states.len() >= 2);
    let dropped_short = before - trajectories.len();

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
    let mapping = Mapping::from_file(&mapping_path)?;
    let bag = Bag::open(bag_path)?;
    extract(&bag, &mapping, mapping_path.as_ref())
}
