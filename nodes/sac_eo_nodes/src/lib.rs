//! The DDS side of the SAC-EO suite: shared DDS setup and topics ([`dds`]), raw CDR endpoints
//! ([`raw`]) and the binaries `wire_peer`, `topic`, `bag_replay` and `learner`.

pub mod dds;
pub mod echo;
pub mod inputs;
pub mod learner;
pub mod live_expert;
pub mod raw;
pub mod ros_args;

/// A binary's exit: success, or its error on one line, `NAME: error: what: why: ...` (every
/// cause, outermost first) and exit status 1. Never a backtrace: anyhow's `main() -> Result`
/// prints one for every error whenever RUST_BACKTRACE is set, as it is on many machines, and
/// an error of the user's input is not a bug.
pub fn exit_with(name: &str, result: anyhow::Result<()>) -> std::process::ExitCode {
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("{name}: error: {}", one_line(&error));
            std::process::ExitCode::FAILURE
        }
    }
}

/// `error` and its causes as one line; a cause already quoted by the message above it is left
/// out.
pub fn one_line(error: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in error.chain() {
        let text = cause.to_string().replace('\n', " ");
        if line.contains(&text) {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(&text);
    }
    line
}

/// Default log filter: RustDDS warns about every discovery detail on a pinned loopback setup
/// (no multicast join, locator fallbacks), which would bury the tools' own messages.
const DEFAULT_LOG_FILTER: &str = "warn,rustdds=error,rustdds::network::udp_listener=off,rustdds::dds::pubsub=off,ros2_client=error";

/// Logs to stderr (stdout belongs to the tools' output), filter from `RUST_LOG`.
pub fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(DEFAULT_LOG_FILTER));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .init();
}
