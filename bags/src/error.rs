//! Error types. Every message names the file, topic, field or offset it is about.

use std::path::PathBuf;

/// A definition text that does not parse or does not resolve.
#[derive(Debug, Clone, thiserror::Error, PartialEq, Eq)]
#[error("{}", self.describe())]
pub struct SchemaError {
    pub type_name: String,
    /// 1-based line in the definition text (0 when not about one line).
    pub line: usize,
    pub text: String,
    pub reason: String,
}

impl SchemaError {
    pub fn new(type_name: &str, line: usize, text: &str, reason: &str) -> Self {
        Self {
            type_name: type_name.to_string(),
            line,
            text: text.trim().to_string(),
            reason: reason.to_string(),
        }
    }

    fn describe(&self) -> String {
        if self.line == 0 {
            format!("definition of {}: {}", self.type_name, self.reason)
        } else {
            format!(
                "definition of {}, line {} `{}`: {}",
                self.type_name, self.line, self.text, self.reason
            )
        }
    }
}

/// CDR bytes that do not match their type.
#[derive(Debug, Clone, thiserror::Error, PartialEq, Eq)]
#[error("{type_name} field `{}` at byte offset {offset}: {reason}", self.path.join("."))]
pub struct DecodeError {
    pub type_name: String,
    /// Field path from the root message, e.g. `header.frame_id` or `position[3]`.
    pub path: Vec<String>,
    /// Offset in the serialized message, counting the 4-byte encapsulation header.
    pub offset: usize,
    pub reason: String,
}

/// A dynamic value that does not fit the type it is serialized as.
#[derive(Debug, Clone, thiserror::Error, PartialEq, Eq)]
#[error("{type_name} field `{path}`: {reason}")]
pub struct EncodeError {
    pub type_name: String,
    pub path: String,
    pub reason: String,
}

#[derive(Debug, thiserror::Error)]
pub enum BagError {
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: not a rosbag2 bag (no metadata.yaml, .mcap or .db3 file)", path.display())]
    NotABag { path: PathBuf },
    #[error("{}: {reason}", path.display())]
    Metadata { path: PathBuf, reason: String },
    #[error("{}: lists storage file {file} which does not exist", path.display())]
    MissingFile { path: PathBuf, file: String },
    #[error("{}: at byte offset {offset}: {reason}", path.display())]
    Storage {
        path: PathBuf,
        offset: u64,
        reason: String,
    },
    #[error("{}: sqlite3: {reason}", path.display())]
    Sqlite { path: PathBuf, reason: String },
    #[error("topic {topic}: {source}")]
    Schema { topic: String, source: SchemaError },
    #[error("topic {topic} at log time {log_time_ns} ns: {source}")]
    Decode {
        topic: String,
        log_time_ns: u64,
        source: DecodeError,
    },
    #[error("topic {topic}: {source}")]
    Encode { topic: String, source: EncodeError },
    #[error("topic {topic}: {reason}")]
    Topic { topic: String, reason: String },
    #[error("{}: writing: {reason}", path.display())]
    Write { path: PathBuf, reason: String },
    /// A file that is not read: a FIFO or device, or one over its size cap.
    #[error("{}: {reason}", path.display())]
    InputFile { path: PathBuf, reason: String },
}

impl BagError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }
}
