//! Rust mirror of the `sac_eo_msgs` ROS 2 interface package.
//!
//! Every struct lists its fields in the order of its `.msg` file, because CDR (the ROS 2 wire
//! format) is positional: serde's field order *is* the wire layout. `tests/msg_drift.rs` parses the
//! `.msg` files and fails when a struct drifts from its definition.
//!
//! [`RosMessage`] carries each type's ROS name, DDS type name and the definition text (with its
//! dependencies, in the rosbag2 / MCAP `ros2msg` schema layout) so that tools can decode these
//! messages dynamically or write them into bags.

use serde::{Deserialize, Serialize};

pub mod builtin_interfaces {
    use serde::{Deserialize, Serialize};
    use std::time::{Duration, SystemTime, UNIX_EPOCH};

    /// `builtin_interfaces/msg/Time`.
    #[derive(
        Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
    )]
    pub struct Time {
        pub sec: i32,
        pub nanosec: u32,
    }

    impl Time {
        /// Wall-clock time now (ROS time without a simulated clock).
        pub fn now() -> Self {
            Self::from_system_time(SystemTime::now())
        }

        /// Saturates at the `int32` seconds range of the message instead of wrapping.
        pub fn from_system_time(time: SystemTime) -> Self {
            let since_epoch = time.duration_since(UNIX_EPOCH).unwrap_or(Duration::ZERO);
            Self {
                sec: i32::try_from(since_epoch.as_secs()).unwrap_or(i32::MAX),
                nanosec: since_epoch.subsec_nanos(),
            }
        }

        pub fn as_nanos(&self) -> i64 {
            i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
        }
    }

    pub const TIME_DEFINITION: &str = "int32 sec\nuint32 nanosec\n";
}

pub mod std_msgs {
    use super::builtin_interfaces::Time;
    use serde::{Deserialize, Serialize};

    /// `std_msgs/msg/Header`.
    #[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
    pub struct Header {
        pub stamp: Time,
        pub frame_id: String,
    }

    impl Header {
        /// A header stamped with the wall-clock time now and an empty frame id.
        pub fn now() -> Self {
            Self {
                stamp: Time::now(),
                frame_id: String::new(),
            }
        }
    }

    pub const HEADER_DEFINITION: &str = "builtin_interfaces/Time stamp\nstring frame_id\n";
}

pub use builtin_interfaces::Time;
pub use std_msgs::Header;

/// The ROS package these messages belong to.
pub const PACKAGE: &str = "sac_eo_msgs";

/// What a tool needs to name, match and decode one message type without generated code.
pub trait RosMessage: Serialize + for<'de> Deserialize<'de> {
    /// The short name, e.g. `Transition`.
    const NAME: &'static str;
    /// The `.msg` text of this type alone.
    const DEFINITION: &'static str;

    /// The ROS 2 type name, e.g. `sac_eo_msgs/msg/Transition`.
    fn ros_type_name() -> String {
        format!("{PACKAGE}/msg/{}", Self::NAME)
    }

    /// The DDS type name the ROS 2 middleware uses, e.g. `sac_eo_msgs::msg::dds_::Transition_`.
    fn dds_type_name() -> String {
        format!("{PACKAGE}::msg::dds_::{}_", Self::NAME)
    }

    /// The definition with every dependency appended, as rosbag2 stores it in a `ros2msg` schema.
    fn full_definition() -> String {
        full_definition(Self::DEFINITION)
    }
}

const SCHEMA_SEPARATOR: &str =
    "================================================================================";

/// Every message of this package has a header, which depends on `builtin_interfaces/Time`: those
/// two are the only dependencies to append.
fn full_definition(definition: &str) -> String {
    let mut text = definition.to_owned();
    if !text.ends_with('\n') {
        text.push('\n');
    }
    for (name, dependency) in [
        ("std_msgs/Header", std_msgs::HEADER_DEFINITION),
        (
            "builtin_interfaces/Time",
            builtin_interfaces::TIME_DEFINITION,
        ),
    ] {
        text.push_str(SCHEMA_SEPARATOR);
        text.push_str("\nMSG: ");
        text.push_str(name);
        text.push('\n');
        text.push_str(dependency);
    }
    text
}

macro_rules! ros_message {
    ($name:ident, $file:literal) => {
        impl RosMessage for $name {
            const NAME: &'static str = stringify!($name);
            const DEFINITION: &'static str = include_str!(concat!("../msg/", $file));
        }

        #[cfg(feature = "ros2-client")]
        impl ros2_client::Message for $name {}
    };
}

/// `sac_eo_msgs/msg/Action`: the learner's answer to one state of one env.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Action {
    pub header: Header,
    pub env_id: u32,
    pub episode: u32,
    pub step: u32,
    pub action: Vec<f64>,
}
ros_message!(Action, "Action.msg");

/// `sac_eo_msgs/msg/EnvSpec`: what a bridge simulates (latched).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct EnvSpec {
    pub header: Header,
    pub bridge_id: String,
    pub task: String,
    pub first_env_id: u32,
    pub num_envs: u32,
    pub observation_size: u32,
    pub observation_names: Vec<String>,
    pub action_size: u32,
    pub action_low: Vec<f64>,
    pub action_high: Vec<f64>,
    pub episode_length: u32,
    pub control_timestep: f64,
    pub seed: u32,
}
ros_message!(EnvSpec, "EnvSpec.msg");

/// `sac_eo_msgs/msg/EpisodeReturn`: the return of one finished episode.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct EpisodeReturn {
    pub header: Header,
    pub episode: u32,
    pub length: u32,
    pub episode_return: f64,
}
ros_message!(EpisodeReturn, "EpisodeReturn.msg");

/// `sac_eo_msgs/msg/ExpertState`: one observation-only demonstration state.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ExpertState {
    pub header: Header,
    pub episode: u32,
    pub step: u32,
    pub state: Vec<f64>,
    pub terminal: bool,
}
ros_message!(ExpertState, "ExpertState.msg");

/// `sac_eo_msgs/msg/LearnerStatus`: the learner's progress.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LearnerStatus {
    pub header: Header,
    pub phase: String,
    pub env_steps: u64,
    pub updates: u64,
    pub episodes: u32,
    pub last_episode_return: f64,
    pub last_eval_return: f64,
    pub eps_k: f64,
    pub delta_max: f64,
    pub alpha: f64,
    pub critic_loss: f64,
    pub actor_loss: f64,
    pub model_loss: f64,
    pub j_pi_action_gradient: f64,
    pub expert_action_gradient: f64,
    pub updates_per_s: f64,
    pub env_steps_per_s: f64,
    pub expert_states: u32,
    pub dropped_wrong_size: u64,
    pub dropped_non_finite: u64,
    pub dropped_unknown_env: u64,
    pub dropped_out_of_order: u64,
    pub dropped_expert_states: u64,
}
ros_message!(LearnerStatus, "LearnerStatus.msg");

/// `sac_eo_msgs/msg/Observation`: the first observation of an episode.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    pub header: Header,
    pub env_id: u32,
    pub episode: u32,
    pub observation: Vec<f64>,
}
ros_message!(Observation, "Observation.msg");

/// `sac_eo_msgs/msg/Transition`: one complete environment step.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Transition {
    pub header: Header,
    pub env_id: u32,
    pub episode: u32,
    pub step: u32,
    pub observation: Vec<f64>,
    pub action: Vec<f64>,
    pub reward: f64,
    pub next_observation: Vec<f64>,
    pub terminal: bool,
    pub truncated: bool,
    pub fallback_action: bool,
}
ros_message!(Transition, "Transition.msg");

/// Short name and full `ros2msg` definition of every message of the package, for tools that
/// decode by type name (topic echo, bag writers).
pub fn all_definitions() -> Vec<(String, String)> {
    fn entry<M: RosMessage>() -> (String, String) {
        (M::ros_type_name(), M::full_definition())
    }
    vec![
        entry::<Action>(),
        entry::<EnvSpec>(),
        entry::<EpisodeReturn>(),
        entry::<ExpertState>(),
        entry::<LearnerStatus>(),
        entry::<Observation>(),
        entry::<Transition>(),
    ]
}
