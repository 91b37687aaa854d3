//! rosbag2 `metadata.yaml`: reading every version (1-9, and files without a version key) and
//! writing version 9 with every key. QoS profiles are one YAML string up to v8 and a YAML list
//! from v9; both parse into [`Qos`].

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};
use serde_yaml::Value as Yaml;

use crate::error::BagError;

/// Seconds and nanoseconds of a QoS duration.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct QosTime {
    pub sec: i64,
    pub nsec: u64,
}

impl QosTime {
    /// rmw's "infinite" duration as rosbag2 records it.
    pub const INFINITE: QosTime = QosTime {
        sec: 9_223_372_036,
        nsec: 854_775_807,
    };
}

/// One offered QoS profile. Policies are rmw names in lower case (`keep_last`, `reliable`,
/// `transient_local`, `automatic`, ...), the spelling metadata v9 uses.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Qos {
    pub history: String,
    pub depth: u64,
    pub reliability: String,
    pub durability: String,
    pub deadline: QosTime,
    pub lifespan: QosTime,
    pub liveliness: String,
    pub liveliness_lease_duration: QosTime,
    pub avoid_ros_namespace_conventions: bool,
}

impl Qos {
    /// Reliable, volatile, keep last `depth`, no deadline or lifespan.
    pub fn reliable(depth: u64) -> Self {
        Self {
            history: "keep_last".to_string(),
            depth,
            reliability: "reliable".to_string(),
            durability: "volatile".to_string(),
            deadline: QosTime::INFINITE,
            lifespan: QosTime::INFINITE,
            liveliness: "automatic".to_string(),
            liveliness_lease_duration: QosTime::INFINITE,
            avoid_ros_namespace_conventions: false,
        }
    }

    /// Like [`Qos::reliable`] but transient local (latched), as for `/sac_eo/env_spec`.
    pub fn transient_local(depth: u64) -> Self {
        Self {
            durability: "transient_local".to_string(),
            ..Self::reliable(depth)
        }
    }

    /// `reliable/volatile/keep_last(10)`, the one-line form `bag info` prints.
    pub fn summary(&self) -> String {
        let history = if self.history == "keep_last" {
            format!("keep_last({})", self.depth)
        } else {
            self.history.clone()
        };
        format!("{}/{}/{}", self.reliability, self.durability, history)
    }
}

const HISTORY: &[&str] = &["system_default", "keep_last", "keep_all", "unknown"];
const RELIABILITY: &[&str] = &[
    "system_default",
    "reliable",
    "best_effort",
    "unknown",
    "best_available",
];
const DURABILITY: &[&str] = &[
    "system_default",
    "transient_local",
    "volatile",
    "unknown",
    "best_available",
];
const LIVELINESS: &[&str] = &[
    "system_default",
    "automatic",
    "manual_by_node",
    "manual_by_topic",
    "unknown",
    "best_available",
];

fn policy(value: Option<&Yaml>, names: &[&str]) -> String {
    match value {
        Some(Yaml::Number(n)) => n
            .as_u64()
            .and_then(|i| names.get(i as usize))
            .map_or("unknown", |s| s)
            .to_string(),
        Some(Yaml::String(s)) => s.to_lowercase(),
        _ => "unknown".to_string(),
    }
}

fn qos_time(value: Option<&Yaml>) -> QosTime {
    let get = |k: &str| value.and_then(|v| v.get(k));
    QosTime {
        sec: get("sec").and_then(Yaml::as_i64).unwrap_or(0),
        nsec: get("nsec").and_then(Yaml::as_u64).unwrap_or(0),
    }
}

/// Parse offered QoS profiles from a YAML list or a YAML string holding one (empty: none).
pub fn parse_qos(value: &Yaml) -> Result<Vec<Qos>, String> {
    let list = match value {
        Yaml::Null => return Ok(Vec::new()),
        Yaml::String(s) if s.trim().is_empty() => return Ok(Vec::new()),
        Yaml::String(s) => {
            serde_yaml::from_str::<Yaml>(s).map_err(|e| format!("offered_qos_profiles: {e}"))?
        }
        other => other.clone(),
    };
    let Yaml::Sequence(items) = list else {
        return Err("offered_qos_profiles is not a list".to_string());
    };
    Ok(items
        .iter()
        .map(|item| Qos {
            history: policy(item.get("history"), HISTORY),
            depth: item.get("depth").and_then(Yaml::as_u64).unwrap_or(0),
            reliability: policy(item.get("reliability"), RELIABILITY),
            durability: policy(item.get("durability"), DURABILITY),
            deadline: qos_time(item.get("deadline")),
            lifespan: qos_time(item.get("lifespan")),
            liveliness: policy(item.get("liveliness"), LIVELINESS),
            liveliness_lease_duration: qos_time(item.get("liveliness_lease_duration")),
            avoid_ros_namespace_conventions: item
                .get("avoid_ros_namespace_conventions")
                .and_then(Yaml::as_bool)
                .unwrap_or(false),
        })
        .collect())
}

/// The QoS list as YAML text: the MCAP channel metadata value, and what v9 metadata lists.
pub fn qos_yaml_text(profiles: &[Qos]) -> String {
    if profiles.is_empty() {
        return String::new();
    }
    serde_yaml::to_string(profiles)
        .expect("QoS profiles serialize")
        .trim_end()
        .to_string()
}

/// One topic of `topics_with_message_count`.
#[derive(Clone, Debug, PartialEq)]
pub struct TopicMetadata {
    pub name: String,
    pub type_name: String,
    pub serialization_format: String,
    pub offered_qos_profiles: Vec<Qos>,
    pub type_description_hash: String,
    pub message_count: u64,
}

/// One entry of `files` (v5+).
#[derive(Clone, Debug, PartialEq)]
pub struct FileMetadata {
    pub path: String,
    pub starting_time_ns: u64,
    pub duration_ns: u64,
    pub message_count: u64,
}

/// The contents of `metadata.yaml`.
#[derive(Clone, Debug, PartialEq)]
pub struct Metadata {
    /// 0 when the file has no version key.
    pub version: u32,
    pub storage_identifier: String,
    pub relative_file_paths: Vec<String>,
    pub starting_time_ns: u64,
    pub duration_ns: u64,
    pub message_count: u64,
    pub topics: Vec<TopicMetadata>,
    pub compression_format: String,
    pub compression_mode: String,
    pub files: Vec<FileMetadata>,
    pub custom_data: BTreeMap<String, String>,
    pub ros_distro: String,
}

fn u64_at(v: &Yaml, outer: &str, inner: &str) -> u64 {
    v.get(outer)
        .and_then(|o| o.get(inner))
        .and_then(Yaml::as_u64)
        .unwrap_or(0)
}

fn str_at(v: &Yaml, key: &str) -> String {
    v.get(key).and_then(Yaml::as_str).unwrap_or("").to_string()
}

impl Metadata {
    pub fn read(path: &Path) -> Result<Self, BagError> {
        let text = crate::input_file::read_text_capped(
            path,
            "metadata.yaml",
            crate::input_file::MAX_METADATA_BYTES,
        )?;
        Self::parse(&text).map_err(|reason| BagError::Metadata {
            path: path.to_path_buf(),
            reason,
        })
    }

    pub fn parse(text: &str) -> Result<Self, String> {
        let root: Yaml = serde_yaml::from_str(text).map_err(|e| format!("not valid YAML: {e}"))?;
        let info = root
            .get("rosbag2_bagfile_information")
            .ok_or("no `rosbag2_bagfile_information` key")?;
        let version = match info.get("version") {
            None => 0,
            Some(v) => v
                .as_u64()
                .and_then(|v| u32::try_from(v).ok())
                .ok_or_else(|| format!("version {v:?} is not a number"))?,
        };
        if version > 9 {
            return Err(format!(
                "metadata version {version} is newer than 9, the newest known"
            ));
        }
        let mut topics = Vec::new();
        if let Some(Yaml::Sequence(list)) = info.get("topics_with_message_count") {
            for (i, entry) in list.iter().enumerate() {
                let meta = entry.get("topic_metadata").ok_or_else(|| {
                    format!("topics_with_message_count[{i}] has no topic_metadata")
                })?;
                let name = str_at(meta, "name");
                let qos = parse_qos(meta.get("offered_qos_profiles").unwrap_or(&Yaml::Null))
                    .map_err(|e| format!("topic {name}: {e}"))?;
                topics.push(TopicMetadata {
                    type_name: str_at(meta, "type"),
                    serialization_format: str_at(meta, "serialization_format"),
                    offered_qos_profiles: qos,
                    type_description_hash: str_at(meta, "type_description_hash"),
                    message_count: entry
                        .get("message_count")
                        .and_then(Yaml::as_u64)
                        .unwrap_or(0),
                    name,
                });
            }
        }
        let relative_file_paths = match info.get("relative_file_paths") {
            Some(Yaml::Sequence(list)) => list
                .iter()
                .map(|p| {
                    p.as_str()
                        .map(str::to_string)
                        .ok_or("relative_file_paths holds a non-string")
                })
                .collect::<Result<_, _>>()?,
            _ => Vec::new(),
        };
        let files = match info.get("files") {
            Some(Yaml::Sequence(list)) => list
                .iter()
                .map(|f| FileMetadata {
                    path: str_at(f, "path"),
                    starting_time_ns: u64_at(f, "starting_time", "nanoseconds_since_epoch"),
                    duration_ns: u64_at(f, "duration", "nanoseconds"),
                    message_count: f.get("message_count").and_then(Yaml::as_u64).unwrap_or(0),
                })
                .collect(),
            _ => Vec::new(),
        };
        let custom_data = match info.get("custom_data") {
            Some(Yaml::Mapping(m)) => m
                .iter()
                .filter_map(|(k, v)| Some((k.as_str()?.to_string(), v.as_str()?.to_string())))
                .collect(),
            _ => BTreeMap::new(),
        };
        Ok(Self {
            version,
            storage_identifier: str_at(info, "storage_identifier"),
            relative_file_paths,
            starting_time_ns: u64_at(info, "starting_time", "nanoseconds_since_epoch"),
            duration_ns: u64_at(info, "duration", "nanoseconds"),
            message_count: info
                .get("message_count")
                .and_then(Yaml::as_u64)
                .unwrap_or(0),
            topics,
            compression_format: str_at(info, "compression_format"),
            compression_mode: str_at(info, "compression_mode"),
            files,
            custom_data,
            ros_distro: str_at(info, "ros_distro"),
        })
    }

    /// Version 9 YAML with every key.
    pub fn to_yaml_v9(&self) -> String {
        #[derive(Serialize)]
        struct Root<'a> {
            rosbag2_bagfile_information: Info<'a>,
        }
        #[derive(Serialize)]
        struct Nanos {
            nanoseconds: u64,
        }
        #[derive(Serialize)]
        struct Since {
            nanoseconds_since_epoch: u64,
        }
        #[derive(Serialize)]
        struct TopicMeta<'a> {
            name: &'a str,
            #[serde(rename = "type")]
            type_name: &'a str,
            serialization_format: &'a str,
            offered_qos_profiles: &'a [Qos],
            type_description_hash: &'a str,
        }
        #[derive(Serialize)]
        struct TopicCount<'a> {
            topic_metadata: TopicMeta<'a>,
            message_count: u64,
        }
        #[derive(Serialize)]
        struct File<'a> {
            path: &'a str,
            starting_time: Since,
            duration: Nanos,
            message_count: u64,
        }
        #[derive(Serialize)]
        struct Info<'a> {
            version: u32,
            storage_identifier: &'a str,
            duration: Nanos,
            starting_time: Since,
            message_count: u64,
            topics_with_message_count: Vec<TopicCount<'a>>,
            compression_format: &'a str,
            compression_mode: &'a str,
            relative_file_paths: &'a [String],
            files: Vec<File<'a>>,
            custom_data: &'a BTreeMap<String, String>,
            ros_distro: &'a str,
        }
        let info = Info {
            version: 9,
            storage_identifier: &self.storage_identifier,
            duration: Nanos {
                nanoseconds: self.duration_ns,
            },
            starting_time: Since {
                nanoseconds_since_epoch: self.starting_time_ns,
            },
            message_count: self.message_count,
            topics_with_message_count: self
                .topics
                .iter()
                .map(|t| TopicCount {
                    topic_metadata: TopicMeta {
                        name: &t.name,
                        type_name: &t.type_name,
                        serialization_format: &t.serialization_format,
                        offered_qos_profiles: &t.offered_qos_profiles,
                        type_description_hash: &t.type_description_hash,
                    },
                    message_count: t.message_count,
                })
                .collect(),
            compression_format: &self.compression_format,
            compression_mode: &self.compression_mode,
            relative_file_paths: &self.relative_file_paths,
            files: self
                .files
                .iter()
                .map(|f| File {
                    path: &f.path,
                    starting_time: Since {
                        nanoseconds_since_epoch: f.starting_time_ns,
                    },
                    duration: Nanos {
                        nanoseconds: f.duration_ns,
                    },
                    message_count: f.message_count,
                })
                .collect(),
            custom_data: &self.custom_data,
            ros_distro: &self.ros_distro,
        };
        serde_yaml::to_string(&Root {
            rosbag2_bagfile_information: info,
        })
        .expect("metadata serializes")
    }
}
