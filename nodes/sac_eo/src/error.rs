use std::path::PathBuf;

/// Everything the engine can refuse, naming the input, field and value at fault.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("config field `{field}` = {value}: {reason}")]
    Config {
        field: &'static str,
        value: String,
        reason: &'static str,
    },
    #[error("{what} field `{field}`: expected {expected} values, got {got}")]
    WrongLength {
        what: &'static str,
        field: &'static str,
        expected: usize,
        got: usize,
    },
    #[error("{what} field `{field}`[{index}] is {value}: NaN/inf is rejected")]
    NonFinite {
        what: &'static str,
        field: &'static str,
        index: usize,
        value: f32,
    },
    #[error(
        "config field `{field}` = {value}: the agent was built with {built}; a loaded agent \
         continues with its own config, except learning_starts and random_steps"
    )]
    Continue {
        field: String,
        value: String,
        built: String,
    },
    #[error("expert trajectory {trajectory}: {reason}")]
    Expert { trajectory: usize, reason: String },
    #[error("checkpoint {path}: {reason}")]
    Checkpoint { path: PathBuf, reason: String },
    #[error("checkpoint {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("worker thread pool: {0}")]
    ThreadPool(String),
}
