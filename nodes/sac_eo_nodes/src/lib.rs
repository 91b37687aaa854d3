//! The DDS side of the SAC-EO suite: shared DDS setup and topics ([`dds`]), raw CDR endpoints
//! ([`raw`]) and the binaries `wire_peer`, `topic`, `bag_replay` and `learner`.

pub mod dds;
pub mod echo;
pub mod inputs;
pub mod learner;
pub mod live_expert;
pub mod raw;
pub mod ros_args;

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
