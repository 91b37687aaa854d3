//! ROS 2 command-line arguments and parameter files, without a ROS install.
//!
//! `ros2 run <pkg> <node> --ros-args --params-file F -p name:=value -r __ns:=/ns -r __node:=n`
//! and launch files hand a node exactly these arguments; parsing them the way rcl does lets the
//! same command line work here and on a ROS host. Parameter files are rcl's YAML layout:
//!
//! ```yaml
//! learner:            # or /ns/learner, /**, /**/learner, /ns/*
//!   ros__parameters:
//!     batch_size: 256
//!     model:
//!       lr: 1.0e-3    # parameter "model.lr"
//! ```
//!
//! Precedence follows rcl: files in command-line order, entries of one file in document order,
//! then `-p` overrides, the last assignment of a name winning.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

use serde_yaml::Value as Yaml;

const PARAMETERS_KEY: &str = "ros__parameters";

#[derive(Debug, thiserror::Error)]
pub enum RosArgsError {
    #[error("ROS argument {flag} needs a value")]
    MissingValue { flag: String },
    #[error("unknown ROS argument {argument:?} (known: --params-file, -p/--param, -r/--remap, --log-level, -e/--enclave, --enable/--disable-* logging flags)")]
    Unknown { argument: String },
    #[error("{flag} {value:?}: expected name:=value")]
    NotAnAssignment { flag: String, value: String },
    #[error("-r __ns:={value}: a namespace must be absolute, e.g. /robot1")]
    RelativeNamespace { value: String },
    #[error("-r __node:={value}: a node name is letters, digits and underscores, not starting with a digit")]
    BadNodeName { value: String },
    #[error("parameter {name} from {origin}: {reason}")]
    BadValue {
        name: String,
        origin: String,
        reason: String,
    },
}

#[derive(Debug, thiserror::Error)]
pub enum ParamError {
    #[error("cannot read parameter file {path}: {reason}")]
    Read { path: PathBuf, reason: String },
    #[error("parameter file {path}: {reason}")]
    Format { path: PathBuf, reason: String },
    #[error("parameter {name} from {origin}: {reason}")]
    BadValue {
        name: String,
        origin: String,
        reason: String,
    },
    #[error("parameter {name} (from {origin}) is {found}, expected {expected}")]
    WrongType {
        name: String,
        origin: String,
        expected: &'static str,
        found: &'static str,
    },
    #[error("unknown parameter {name} (from {origin}); known parameters: {known}")]
    Unknown {
        name: String,
        origin: String,
        known: String,
    },
}

/// A parameter value with ROS 2's types.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamValue {
    Bool(bool),
    Integer(i64),
    Double(f64),
    String(String),
    BoolArray(Vec<bool>),
    IntegerArray(Vec<i64>),
    DoubleArray(Vec<f64>),
    StringArray(Vec<String>),
    /// `[]`: fits any array type.
    EmptyArray,
}

impl ParamValue {
    pub fn type_name(&self) -> &'static str {
        match self {
            Self::Bool(_) => "a bool",
            Self::Integer(_) => "an integer",
            Self::Double(_) => "a double",
            Self::String(_) => "a string",
            Self::BoolArray(_) => "a bool array",
            Self::IntegerArray(_) => "an integer array",
            Self::DoubleArray(_) => "a double array",
            Self::StringArray(_) => "a string array",
            Self::EmptyArray => "an empty array",
        }
    }

    /// The value of a YAML scalar or sequence, as rcl types it.
    pub fn from_yaml(value: &Yaml) -> Result<Self, String> {
        match value {
            Yaml::Bool(flag) => Ok(Self::Bool(*flag)),
            Yaml::Number(number) => number
                .as_i64()
                .map(Self::Integer)
                .or_else(|| number.as_f64().map(Self::Double))
                .ok_or_else(|| format!("number {number} does not fit a 64-bit integer or double")),
            Yaml::String(text) => Ok(Self::String(text.clone())),
            Yaml::Sequence(items) => Self::from_yaml_sequence(items),
            Yaml::Null => Err("has no value".to_owned()),
            Yaml::Mapping(_) => Err("is a mapping, not a value".to_owned()),
            Yaml::Tagged(tagged) => Self::from_yaml(&tagged.value),
        }
    }

    fn from_yaml_sequence(items: &[Yaml]) -> Result<Self, String> {
        let scalars = items
            .iter()
            .map(Self::from_yaml)
            .collect::<Result<Vec<_>, _>>()?;
        let Some(first) = scalars.first() else {
            return Ok(Self::EmptyArray);
        };
        let mixed = || {
            format!(
                "array mixes {} with other types: {:?}",
                first.type_name(),
                scalars
            )
        };
        match first {
            Self::Bool(_) => scalars
                .iter()
                .map(|item| match item {
                    Self::Bool(flag) => Ok(*flag),
                    _ => Err(mixed()),
                })
                .collect::<Result<_, _>>()
                .map(Self::BoolArray),
            Self::String(_) => scalars
                .iter()
                .map(|item| match item {
                    Self::String(text) => Ok(text.clone()),
                    _ => Err(mixed()),
                })
                .collect::<Result<_, _>>()
                .map(Self::StringArray),
            Self::Integer(_) | Self::Double(_) => {
                if scalars.iter().all(|item| matches!(item, Self::Integer(_))) {
                    return Ok(Self::IntegerArray(
                        scalars
                            .iter()
                            .map(|item| match item {
                                Self::Integer(value) => *value,
                                _ => unreachable!("checked above"),
                            })
                            .collect(),
                    ));
                }
                // `[1, 0.5]` means doubles: promoting the integers loses nothing a user meant.
                scalars
                    .iter()
                    .map(|item| match item {
                        Self::Integer(value) => Ok(*value as f64),
                        Self::Double(value) => Ok(*value),
                        _ => Err(mixed()),
                    })
                    .collect::<Result<_, _>>()
                    .map(Self::DoubleArray)
            }
            _ => Err("arrays of arrays are not ROS parameters".to_owned()),
        }
    }
}

impl ParamValue {
    /// The JSON value of this parameter (integers stay integers); `None` for a non-finite double.
    pub fn to_json(&self) -> Option<serde_json::Value> {
        use serde_json::Value as Json;
        let double = |value: f64| serde_json::Number::from_f64(value).map(Json::Number);
        Some(match self {
            Self::Bool(value) => Json::Bool(*value),
            Self::Integer(value) => Json::from(*value),
            Self::Double(value) => double(*value)?,
            Self::String(value) => Json::String(value.clone()),
            Self::BoolArray(values) => Json::from(values.clone()),
            Self::IntegerArray(values) => Json::from(values.clone()),
            Self::DoubleArray(values) => {
                Json::Array(values.iter().map(|&v| double(v)).collect::<Option<_>>()?)
            }
            Self::StringArray(values) => Json::from(values.clone()),
            Self::EmptyArray => Json::Array(Vec::new()),
        })
    }

    /// The YAML value a params file holds for this value.
    pub fn to_yaml(&self) -> Yaml {
        fn sequence<T: Clone + Into<Yaml>>(values: &[T]) -> Yaml {
            Yaml::Sequence(values.iter().cloned().map(Into::into).collect())
        }
        match self {
            Self::Bool(value) => Yaml::Bool(*value),
            Self::Integer(value) => Yaml::Number((*value).into()),
            Self::Double(value) => Yaml::Number((*value).into()),
            Self::String(value) => Yaml::String(value.clone()),
            Self::BoolArray(values) => sequence(values),
            Self::IntegerArray(values) => sequence(values),
            Self::DoubleArray(values) => sequence(values),
            Self::StringArray(values) => sequence(values),
            Self::EmptyArray => Yaml::Sequence(Vec::new()),
        }
    }
}

impl fmt::Display for ParamValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Bool(value) => write!(f, "{value}"),
            Self::Integer(value) => write!(f, "{value}"),
            Self::Double(value) => write!(f, "{value:?}"),
            Self::String(value) => write!(f, "{value:?}"),
            Self::BoolArray(values) => write!(f, "{values:?}"),
            Self::IntegerArray(values) => write!(f, "{values:?}"),
            Self::DoubleArray(values) => write!(f, "{values:?}"),
            Self::StringArray(values) => write!(f, "{values:?}"),
            Self::EmptyArray => write!(f, "[]"),
        }
    }
}

/// Parses a `-p name:=value` value the way rcl does: as a YAML scalar or flow sequence.
pub fn parse_param_value(text: &str) -> Result<ParamValue, String> {
    let yaml: Yaml = serde_yaml::from_str(text).map_err(|error| format!("not YAML: {error}"))?;
    ParamValue::from_yaml(&yaml)
}

/// One `-p name:=value`.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamOverride {
    pub name: String,
    pub value: ParamValue,
    /// The argument as written, to name it in errors.
    pub argument: String,
}

/// What the `--ros-args` sections of a command line said; everything else is in `app_args`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RosArgs {
    /// The program name and the node's own arguments, ROS arguments removed.
    pub app_args: Vec<String>,
    pub params_files: Vec<PathBuf>,
    /// `-p` assignments in command-line order.
    pub param_overrides: Vec<ParamOverride>,
    /// `-r __ns:=/ns`.
    pub namespace: Option<String>,
    /// `-r __node:=name` (or `__name`).
    pub node_name: Option<String>,
    /// Topic and service remaps `from:=to`, in command-line order.
    pub remaps: Vec<(String, String)>,
    pub log_level: Option<String>,
}

impl RosArgs {
    /// The process's own command line.
    pub fn from_env() -> Result<Self, RosArgsError> {
        Self::parse(std::env::args())
    }

    pub fn parse<I, S>(args: I) -> Result<Self, RosArgsError>
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        let mut parsed = Self::default();
        let mut args = args.into_iter().map(Into::into);
        let mut in_ros_args = false;
        while let Some(argument) = args.next() {
            if !in_ros_args {
                if argument == "--ros-args" {
                    in_ros_args = true;
                } else {
                    parsed.app_args.push(argument);
                }
                continue;
            }
            let mut value_of = |flag: &str| {
                args.next().ok_or_else(|| RosArgsError::MissingValue {
                    flag: flag.to_owned(),
                })
            };
            match argument.as_str() {
                "--" => in_ros_args = false,
                "--ros-args" => {}
                "--params-file" => parsed.params_files.push(value_of(&argument)?.into()),
                "-p" | "--param" => {
                    let assignment = value_of(&argument)?;
                    let (name, text) = split_assignment(&argument, &assignment)?;
                    let value =
                        parse_param_value(text).map_err(|reason| RosArgsError::BadValue {
                            name: name.to_owned(),
                            origin: format!("-p {assignment}"),
                            reason,
                        })?;
                    parsed.param_overrides.push(ParamOverride {
                        name: name.to_owned(),
                        value,
                        argument: format!("-p {assignment}"),
                    });
                }
                "-r" | "--remap" => {
                    let assignment = value_of(&argument)?;
                    let (from, to) = split_assignment(&argument, &assignment)?;
                    parsed.add_remap(from, to)?;
                }
                "--log-level" => parsed.log_level = Some(value_of(&argument)?),
                "-e" | "--enclave" | "--log-config-file" | "--log-file-name" => {
                    value_of(&argument)?;
                }
                "--enable-rosout-logs"
                | "--disable-rosout-logs"
                | "--enable-stdout-logs"
                | "--disable-stdout-logs"
                | "--enable-external-lib-logs"
                | "--disable-external-lib-logs" => {}
                _ => return Err(RosArgsError::Unknown { argument }),
            }
        }
        Ok(parsed)
    }

    fn add_remap(&mut self, from: &str, to: &str) -> Result<(), RosArgsError> {
        // `node:from:=to` applies to one node only; this process runs one node, so the prefix
        // is checked when the node name is known (see `remaps_for`). Special names have none.
        match from {
            "__ns" => {
                if !to.starts_with('/') {
                    return Err(RosArgsError::RelativeNamespace {
                        value: to.to_owned(),
                    });
                }
                self.namespace = Some(to.to_owned());
            }
            "__node" | "__name" => {
                let valid = to.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
                    && to.chars().next().is_some_and(|c| !c.is_ascii_digit());
                if !valid {
                    return Err(RosArgsError::BadNodeName {
                        value: to.to_owned(),
                    });
                }
                self.node_name = Some(to.to_owned());
            }
            _ => self.remaps.push((from.to_owned(), to.to_owned())),
        }
        Ok(())
    }

    /// The node name: `-r __node:=` if given, else the default.
    pub fn node_name_or(&self, default: &str) -> String {
        self.node_name.clone().unwrap_or_else(|| default.to_owned())
    }

    /// The namespace: `-r __ns:=` if given, else `/`.
    pub fn namespace(&self) -> String {
        self.namespace.clone().unwrap_or_else(|| "/".to_owned())
    }

    /// The topic name after the remaps (the first matching rule wins, as in rcl). `name` is
    /// absolute; rules may name it absolutely or relative to the namespace.
    pub fn remap_topic(&self, node_name: &str, name: &str) -> String {
        let namespace = self.namespace();
        let absolute = |topic: &str| {
            if topic.starts_with('/') {
                topic.to_owned()
            } else if namespace == "/" {
                format!("/{topic}")
            } else {
                format!("{namespace}/{topic}")
            }
        };
        for (from, to) in &self.remaps {
            let from = match from.split_once(':') {
                Some((node, rule)) if node == node_name => rule,
                Some(_) => continue,
                None => from.as_str(),
            };
            if absolute(from) == name {
                return absolute(to);
            }
        }
        name.to_owned()
    }

    /// The parameters of node `default_name` (or its `__node` remap) in this namespace: the
    /// params files, then the `-p` overrides.
    pub fn load_parameters(&self, default_name: &str) -> Result<Parameters, ParamError> {
        let fully_qualified =
            fully_qualified_name(&self.namespace(), &self.node_name_or(default_name));
        let mut parameters = Parameters::default();
        for path in &self.params_files {
            parameters.merge_file(path, &fully_qualified)?;
        }
        for assignment in &self.param_overrides {
            parameters.set(
                &assignment.name,
                assignment.value.clone(),
                assignment.argument.clone(),
            );
        }
        Ok(parameters)
    }
}

fn split_assignment<'a>(
    flag: &str,
    assignment: &'a str,
) -> Result<(&'a str, &'a str), RosArgsError> {
    match assignment.split_once(":=") {
        Some((name, value)) if !name.is_empty() => Ok((name, value)),
        _ => Err(RosArgsError::NotAnAssignment {
            flag: flag.to_owned(),
            value: assignment.to_owned(),
        }),
    }
}

fn fully_qualified_name(namespace: &str, name: &str) -> String {
    if namespace == "/" {
        format!("/{name}")
    } else {
        format!("{}/{name}", namespace.trim_end_matches('/'))
    }
}

/// Whether a params-file node key (`learner`, `/ns/learner`, `/**`, `/ns/*`) names this node.
/// Keys are absolute (rcl adds the leading slash); `*` matches within one name token, `**`
/// matches any number of tokens.
pub fn node_key_matches(key: &str, fully_qualified_name: &str) -> bool {
    let key = key.trim_start_matches('/');
    let pattern: Vec<&str> = key.split('/').collect();
    let tokens: Vec<&str> = fully_qualified_name
        .trim_start_matches('/')
        .split('/')
        .collect();
    tokens_match(&pattern, &tokens)
}

fn tokens_match(pattern: &[&str], tokens: &[&str]) -> bool {
    match pattern.split_first() {
        None => tokens.is_empty(),
        Some((&"**", rest)) => (0..=tokens.len()).any(|skip| tokens_match(rest, &tokens[skip..])),
        Some((first, rest)) => tokens.split_first().is_some_and(|(token, remaining)| {
            glob_token(first, token) && tokens_match(rest, remaining)
        }),
    }
}

/// `*` matches any run of characters inside one token.
fn glob_token(pattern: &str, token: &str) -> bool {
    match pattern.split_once('*') {
        None => pattern == token,
        Some((prefix, rest)) => {
            let Some(after_prefix) = token.strip_prefix(prefix) else {
                return false;
            };
            (0..=after_prefix.len())
                .filter(|&index| after_prefix.is_char_boundary(index))
                .any(|index| glob_token(rest, &after_prefix[index..]))
        }
    }
}

/// A node's parameters, each with where it was set (for error messages).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Parameters {
    values: BTreeMap<String, (ParamValue, String)>,
}

impl Parameters {
    pub fn set(&mut self, name: &str, value: ParamValue, origin: String) {
        self.values.insert(name.to_owned(), (value, origin));
    }

    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.values.keys().map(String::as_str)
    }

    pub fn get(&self, name: &str) -> Option<&ParamValue> {
        self.values.get(name).map(|(value, _)| value)
    }

    /// Where `name` was set: `file F (node key K)` or `-p name:=value`.
    pub fn origin(&self, name: &str) -> Option<&str> {
        self.values.get(name).map(|(_, origin)| origin.as_str())
    }

    /// Every parameter with its value, for writing the parameters a run used.
    pub fn iter(&self) -> impl Iterator<Item = (&str, &ParamValue)> {
        self.values
            .iter()
            .map(|(name, (value, _))| (name.as_str(), value))
    }

    /// Adds the entries of a params file that match this node, in document order.
    pub fn merge_file(
        &mut self,
        path: &Path,
        fully_qualified_name: &str,
    ) -> Result<(), ParamError> {
        let text = std::fs::read_to_string(path).map_err(|error| ParamError::Read {
            path: path.to_owned(),
            reason: error.to_string(),
        })?;
        self.merge_yaml(&text, path, fully_qualified_name)
    }

    /// Like [`merge_file`](Self::merge_file), for text already read; `path` names it in errors.
    pub fn merge_yaml(
        &mut self,
        text: &str,
        path: &Path,
        fully_qualified_name: &str,
    ) -> Result<(), ParamError> {
        let format_error = |reason: String| ParamError::Format {
            path: path.to_owned(),
            reason,
        };
        let document: Yaml = serde_yaml::from_str(text)
            .map_err(|error| format_error(format!("not YAML: {error}")))?;
        let Yaml::Mapping(nodes) = document else {
            return Err(format_error(
                "expected a mapping of node names, e.g. `learner: {ros__parameters: ...}`".into(),
            ));
        };
        for (key, entry) in &nodes {
            let Some(key) = key.as_str() else {
                return Err(format_error(format!("node key {key:?} is not a string")));
            };
            let Yaml::Mapping(entry) = entry else {
                return Err(format_error(format!(
                    "node {key}: expected `{PARAMETERS_KEY}:` under it"
                )));
            };
            let Some(parameters) = entry.get(PARAMETERS_KEY) else {
                return Err(format_error(format!(
                    "node {key}: no `{PARAMETERS_KEY}:` key"
                )));
            };
            if !node_key_matches(key, fully_qualified_name) {
                continue;
            }
            let origin = format!("file {} (node key {key})", path.display());
            self.merge_mapping("", parameters, &origin)?;
        }
        Ok(())
    }

    fn merge_mapping(
        &mut self,
        prefix: &str,
        value: &Yaml,
        origin: &str,
    ) -> Result<(), ParamError> {
        let Yaml::Mapping(mapping) = value else {
            return Err(ParamError::BadValue {
                name: prefix.to_owned(),
                origin: origin.to_owned(),
                reason: format!("expected a mapping of parameters, found {value:?}"),
            });
        };
        for (key, value) in mapping {
            let key = key.as_str().map(str::to_owned).unwrap_or_else(|| {
                // Keys like `1` or `true` are still names to ROS.
                serde_yaml::to_string(key)
                    .unwrap_or_default()
                    .trim()
                    .to_owned()
            });
            let name = if prefix.is_empty() {
                key
            } else {
                format!("{prefix}.{key}")
            };
            if matches!(value, Yaml::Mapping(_)) {
                self.merge_mapping(&name, value, origin)?;
                continue;
            }
            let value = ParamValue::from_yaml(value).map_err(|reason| ParamError::BadValue {
                name: name.clone(),
                origin: origin.to_owned(),
                reason,
            })?;
            self.set(&name, value, origin.to_owned());
        }
        Ok(())
    }

    /// A params file (`node_key: ros__parameters: ...`, dotted names nested) that gives these
    /// parameters back when passed with `--params-file`.
    pub fn to_params_file(&self, node_key: &str) -> String {
        let mut root = serde_yaml::Mapping::new();
        for (name, (value, _)) in &self.values {
            let mut parts: Vec<&str> = name.split('.').collect();
            let leaf = parts.pop().unwrap_or_default();
            let mut mapping = &mut root;
            for part in parts {
                let entry = mapping
                    .entry(Yaml::String(part.to_owned()))
                    .or_insert_with(|| Yaml::Mapping(serde_yaml::Mapping::new()));
                if !entry.is_mapping() {
                    // `a: 1` and `a.b: 2` cannot both be nested; keep the later one whole.
                    *entry = Yaml::Mapping(serde_yaml::Mapping::new());
                }
                mapping = entry.as_mapping_mut().expect("made a mapping above");
            }
            mapping.insert(Yaml::String(leaf.to_owned()), value.to_yaml());
        }
        let mut parameters = serde_yaml::Mapping::new();
        parameters.insert(Yaml::String(PARAMETERS_KEY.to_owned()), Yaml::Mapping(root));
        let mut document = serde_yaml::Mapping::new();
        document.insert(Yaml::String(node_key.to_owned()), Yaml::Mapping(parameters));
        serde_yaml::to_string(&Yaml::Mapping(document)).unwrap_or_default()
    }

    /// Fails on the first parameter not in `known` (nor under one of the `prefixes`, which
    /// their reader checks), so that a typo never goes unnoticed.
    pub fn reject_unknown(&self, known: &[&str], prefixes: &[&str]) -> Result<(), ParamError> {
        for (name, (_, origin)) in &self.values {
            let under_prefix = prefixes.iter().any(|prefix| name.starts_with(prefix));
            if !under_prefix
                && !known.contains(&name.as_str())
                && !ROS_STANDARD_PARAMETERS.contains(&name.as_str())
            {
                let prefixed = prefixes.iter().map(|prefix| format!("{prefix}*"));
                return Err(ParamError::Unknown {
                    name: name.clone(),
                    origin: origin.clone(),
                    known: known
                        .iter()
                        .map(|name| name.to_string())
                        .chain(prefixed)
                        .collect::<Vec<_>>()
                        .join(", "),
                });
            }
        }
        Ok(())
    }

    fn typed<T>(
        &self,
        name: &str,
        expected: &'static str,
        convert: impl FnOnce(&ParamValue) -> Option<T>,
    ) -> Result<Option<T>, ParamError> {
        let Some((value, origin)) = self.values.get(name) else {
            return Ok(None);
        };
        convert(value)
            .map(Some)
            .ok_or_else(|| ParamError::WrongType {
                name: name.to_owned(),
                origin: origin.clone(),
                expected,
                found: value.type_name(),
            })
    }

    pub fn bool(&self, name: &str) -> Result<Option<bool>, ParamError> {
        self.typed(name, "a bool", |value| match value {
            ParamValue::Bool(flag) => Some(*flag),
            _ => None,
        })
    }

    pub fn i64(&self, name: &str) -> Result<Option<i64>, ParamError> {
        self.typed(name, "an integer", |value| match value {
            ParamValue::Integer(number) => Some(*number),
            _ => None,
        })
    }

    /// A non-negative integer that fits `u64`.
    pub fn u64(&self, name: &str) -> Result<Option<u64>, ParamError> {
        self.typed(name, "a non-negative integer", |value| match value {
            ParamValue::Integer(number) => u64::try_from(*number).ok(),
            _ => None,
        })
    }

    /// A double; an integer is accepted too (`lr: 1` means 1.0).
    pub fn f64(&self, name: &str) -> Result<Option<f64>, ParamError> {
        self.typed(name, "a double", |value| match value {
            ParamValue::Double(number) => Some(*number),
            ParamValue::Integer(number) => Some(*number as f64),
            _ => None,
        })
    }

    pub fn string(&self, name: &str) -> Result<Option<String>, ParamError> {
        self.typed(name, "a string", |value| match value {
            ParamValue::String(text) => Some(text.clone()),
            _ => None,
        })
    }

    pub fn f64_array(&self, name: &str) -> Result<Option<Vec<f64>>, ParamError> {
        self.typed(name, "a double array", |value| match value {
            ParamValue::DoubleArray(values) => Some(values.clone()),
            ParamValue::IntegerArray(values) => Some(values.iter().map(|&v| v as f64).collect()),
            ParamValue::EmptyArray => Some(Vec::new()),
            _ => None,
        })
    }

    pub fn i64_array(&self, name: &str) -> Result<Option<Vec<i64>>, ParamError> {
        self.typed(name, "an integer array", |value| match value {
            ParamValue::IntegerArray(values) => Some(values.clone()),
            ParamValue::EmptyArray => Some(Vec::new()),
            _ => None,
        })
    }

    pub fn string_array(&self, name: &str) -> Result<Option<Vec<String>>, ParamError> {
        self.typed(name, "a string array", |value| match value {
            ParamValue::StringArray(values) => Some(values.clone()),
            ParamValue::EmptyArray => Some(Vec::new()),
            _ => None,
        })
    }
}

/// Parameters every ROS 2 node accepts; launch files set them freely.
pub const ROS_STANDARD_PARAMETERS: &[&str] = &["use_sim_time"];

#[cfg(test)]
mod tests {
    use super::*;

    fn args(line: &str) -> Result<RosArgs, RosArgsError> {
        RosArgs::parse(line.split_whitespace())
    }

    #[test]
    fn ros_arguments_are_split_from_the_node_arguments() {
        let parsed = args(
            "learner --resume runs/a --ros-args --params-file p.yaml -p batch_size:=64 \
             -r __ns:=/robot1 -r __node:=learner2 -r /sac_eo/action:=/cmd --log-level debug \
             -- --verbose",
        )
        .unwrap();
        assert_eq!(
            parsed.app_args,
            ["learner", "--resume", "runs/a", "--verbose"]
        );
        assert_eq!(parsed.params_files, [PathBuf::from("p.yaml")]);
        assert_eq!(
            parsed.param_overrides,
            [ParamOverride {
                name: "batch_size".to_owned(),
                value: ParamValue::Integer(64),
                argument: "-p batch_size:=64".to_owned()
            }]
        );
        assert_eq!(parsed.namespace(), "/robot1");
        assert_eq!(parsed.node_name_or("learner"), "learner2");
        assert_eq!(parsed.log_level.as_deref(), Some("debug"));
        assert_eq!(parsed.remap_topic("learner2", "/sac_eo/action"), "/cmd");
        assert_eq!(
            parsed.remap_topic("learner2", "/sac_eo/transition"),
            "/sac_eo/transition"
        );
        let plain = args("learner --resume x").unwrap();
        assert_eq!(plain.app_args, ["learner", "--resume", "x"]);
        assert_eq!(plain.namespace(), "/");
        assert_eq!(plain.node_name_or("learner"), "learner");
    }

    #[test]
    fn remaps_may_be_relative_or_for_one_node() {
        let parsed =
            args("x --ros-args -r __ns:=/r1 -r other:status:=/a -r learner:status:=/b").unwrap();
        assert_eq!(parsed.remap_topic("learner", "/r1/status"), "/b");
        assert_eq!(parsed.remap_topic("learner", "/status"), "/status");
    }

    #[test]
    fn param_values_are_typed_like_rcl() {
        let value = |text| parse_param_value(text).unwrap();
        assert_eq!(value("1"), ParamValue::Integer(1));
        assert_eq!(value("-3"), ParamValue::Integer(-3));
        assert_eq!(value("1.5e-3"), ParamValue::Double(1.5e-3));
        assert_eq!(value("true"), ParamValue::Bool(true));
        assert_eq!(
            value("walker-walk"),
            ParamValue::String("walker-walk".into())
        );
        assert_eq!(value("'12'"), ParamValue::String("12".into()));
        assert_eq!(value("[1, 2]"), ParamValue::IntegerArray(vec![1, 2]));
        assert_eq!(value("[1, 0.5]"), ParamValue::DoubleArray(vec![1.0, 0.5]));
        assert_eq!(
            value("[a, b]"),
            ParamValue::StringArray(vec!["a".into(), "b".into()])
        );
        assert_eq!(value("[]"), ParamValue::EmptyArray);
        assert!(parse_param_value("[1, a]").unwrap_err().contains("mixes"));
        assert!(parse_param_value("").unwrap_err().contains("no value"));
    }

    #[test]
    fn bad_ros_arguments_are_named() {
        let error = args("x --ros-args --bogus").unwrap_err();
        assert!(error.to_string().contains("\"--bogus\""), "{error}");
        let error = args("x --ros-args -p batch_size").unwrap_err();
        assert!(error.to_string().contains("batch_size"), "{error}");
        let error = args("x --ros-args --params-file").unwrap_err();
        assert!(
            error.to_string().contains("--params-file needs a value"),
            "{error}"
        );
        assert!(matches!(
            args("x --ros-args -r __ns:=relative").unwrap_err(),
            RosArgsError::RelativeNamespace { .. }
        ));
        assert!(matches!(
            args("x --ros-args -r __node:=9lives").unwrap_err(),
            RosArgsError::BadNodeName { .. }
        ));
        let error = args("x --ros-args -p lr:=[1,").unwrap_err();
        assert!(
            error.to_string().contains("parameter lr from -p lr:=[1,"),
            "{error}"
        );
    }

    #[test]
    fn node_keys_match_like_rcl_wildcards() {
        assert!(node_key_matches("learner", "/learner"));
        assert!(node_key_matches("/learner", "/learner"));
        assert!(!node_key_matches("learner", "/robot1/learner"));
        assert!(node_key_matches("/robot1/learner", "/robot1/learner"));
        assert!(node_key_matches("/**", "/robot1/learner"));
        assert!(node_key_matches("/**", "/learner"));
        assert!(node_key_matches("/**/learner", "/a/b/learner"));
        assert!(node_key_matches("/robot1/*", "/robot1/learner"));
        assert!(!node_key_matches("/robot1/*", "/robot2/learner"));
        assert!(node_key_matches("/learn*", "/learner"));
        assert!(!node_key_matches("/bridge", "/learner"));
    }

    const PARAMS: &str = r#"
/**:
  ros__parameters:
    use_sim_time: false
    batch_size: 32
learner:
  ros__parameters:
    batch_size: 256
    task: walker-walk
    model:
      lr: 1.0e-3
      hidden: [256, 256]
    beta: 100
bridge:
  ros__parameters:
    batch_size: 1
"#;

    #[test]
    fn params_files_merge_in_document_order_then_overrides() {
        let dir = std::env::temp_dir().join(format!("ros_args_test_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("params.yaml");
        std::fs::write(&path, PARAMS).unwrap();
        let parsed = RosArgs::parse([
            "learner",
            "--ros-args",
            "--params-file",
            path.to_str().unwrap(),
            "-p",
            "task:=cheetah-run",
        ])
        .unwrap();
        let parameters = parsed.load_parameters("learner").unwrap();
        assert_eq!(parameters.u64("batch_size").unwrap(), Some(256));
        assert_eq!(
            parameters.string("task").unwrap().as_deref(),
            Some("cheetah-run")
        );
        assert_eq!(parameters.origin("task"), Some("-p task:=cheetah-run"));
        assert_eq!(parameters.f64("model.lr").unwrap(), Some(1e-3));
        assert_eq!(
            parameters.f64("beta").unwrap(),
            Some(100.0),
            "integers read as doubles"
        );
        assert_eq!(
            parameters.i64_array("model.hidden").unwrap(),
            Some(vec![256, 256])
        );
        assert_eq!(parameters.bool("use_sim_time").unwrap(), Some(false));
        assert_eq!(parameters.get("missing"), None);
        let error = parameters.bool("task").unwrap_err();
        assert!(
            error
                .to_string()
                .contains("task (from -p task:=cheetah-run) is a string, expected a bool"),
            "{error}"
        );
        let error = parameters.string("batch_size").unwrap_err();
        assert!(
            error
                .to_string()
                .contains(&format!("file {}", path.display())),
            "{error}"
        );
        let error = parameters
            .reject_unknown(&["batch_size", "task", "model.lr", "model.hidden"], &[])
            .unwrap_err();
        assert!(
            error.to_string().contains("unknown parameter beta"),
            "{error}"
        );
        parameters
            .reject_unknown(&["batch_size", "task", "beta"], &["model."])
            .unwrap();

        // Renamed into a namespace, only the wildcard entry still applies.
        let renamed = RosArgs::parse([
            "learner",
            "--ros-args",
            "--params-file",
            path.to_str().unwrap(),
            "-r",
            "__ns:=/robot1",
        ])
        .unwrap();
        let parameters = renamed.load_parameters("learner").unwrap();
        assert_eq!(parameters.u64("batch_size").unwrap(), Some(32));
        assert_eq!(parameters.get("task"), None);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn params_files_written_read_back_the_same() {
        let mut parameters = Parameters::default();
        let values = [
            ("task", ParamValue::String("walker-walk".into())),
            ("model.lr", ParamValue::Double(1e-3)),
            ("model.hidden", ParamValue::IntegerArray(vec![256, 256])),
            ("model.deep.flag", ParamValue::Bool(true)),
            (
                "networks",
                ParamValue::StringArray(vec!["127.0.0.1".into()]),
            ),
            ("weights", ParamValue::DoubleArray(vec![0.5, 2.0])),
            ("seed", ParamValue::Integer(-4)),
            ("quoted", ParamValue::String("12".into())),
            ("empty", ParamValue::EmptyArray),
        ];
        for (name, value) in &values {
            parameters.set(name, value.clone(), "test".into());
        }
        let text = parameters.to_params_file("learner");
        assert!(text.starts_with("learner:\n  ros__parameters:\n"), "{text}");
        let mut read = Parameters::default();
        read.merge_yaml(&text, Path::new("written.yaml"), "/learner")
            .unwrap();
        for (name, value) in &values {
            assert_eq!(read.get(name), Some(value), "{name} in\n{text}");
        }
        assert_eq!(read.names().count(), values.len());
    }

    #[test]
    fn malformed_params_files_are_named() {
        let path = Path::new("params.yaml");
        let merge = |text: &str| Parameters::default().merge_yaml(text, path, "/learner");
        let error = merge("- a\n- b\n").unwrap_err();
        assert!(
            error
                .to_string()
                .starts_with("parameter file params.yaml: expected a mapping"),
            "{error}"
        );
        let error = merge("learner:\n  batch_size: 3\n").unwrap_err();
        assert!(
            error
                .to_string()
                .contains("node learner: no `ros__parameters:` key"),
            "{error}"
        );
        let error = merge("learner:\n  ros__parameters:\n    lr: ~\n").unwrap_err();
        assert!(
            error
                .to_string()
                .contains("parameter lr from file params.yaml (node key learner): has no value"),
            "{error}"
        );
        let error = merge("learner: [\n").unwrap_err();
        assert!(error.to_string().contains("not YAML"), "{error}");
        let error = RosArgs::parse(["x", "--ros-args", "--params-file", "/nonexistent/p.yaml"])
            .unwrap()
            .load_parameters("x")
            .unwrap_err();
        assert!(
            error
                .to_string()
                .contains("cannot read parameter file /nonexistent/p.yaml"),
            "{error}"
        );
    }
}
