//! The DDS layer every node of the suite shares: a ros2-client `Context`/`Node` pinned to the
//! configured networks, the topics with their types and QoS, and raw (undecoded) endpoints.
//!
//! Discovery is pinned to loopback by default. On a host whose loopback has no MULTICAST flag the
//! RustDDS and Cyclone DDS participants only meet in every start order when both are pinned to
//! 127.0.0.1 (see the design notes); pinning also keeps the traffic off other networks unless a
//! user opens them on purpose.

use std::net::{IpAddr, Ipv4Addr};
use std::time::Duration;

use ros2_client::dds::rustdds;
use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use ros2_client::{
    Context, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, QosProfile,
    Subscription,
};
use rustdds::{DomainParticipantBuilder, QosPolicies, Topic};
use sac_eo_msgs::{
    Action, EnvSpec, EpisodeReturn, ExpertState, LearnerStatus, Observation, RosMessage, Transition,
};
use serde::{de::DeserializeOwned, Serialize};

use crate::raw::{RawCdr, RawCdrAdapter, RawReader, RawWriter};

/// Environment variable ROS 2 reads the domain id from.
pub const DOMAIN_ID_ENV: &str = "ROS_DOMAIN_ID";
/// Comma-separated IP addresses of the interfaces DDS may use (default: loopback only).
pub const NETWORKS_ENV: &str = "SAC_EO_DDS_NETWORKS";
/// The largest domain id whose RTPS ports still fit in 16 bits (ROS 2's documented limit).
pub const MAX_DOMAIN_ID: u16 = 232;
/// Depth of the histories of the step-protocol topics: deep enough that a reliable writer never
/// overwrites a sample its reader has not taken while N envs step in lockstep.
pub const DATA_HISTORY_DEPTH: usize = 4096;
/// Depth of the status topic's history: a late or slow monitor only needs the recent ones.
pub const STATUS_HISTORY_DEPTH: usize = 10;
/// Depth of a latched topic's reader history. The messages have no key, so a keep-last-1 reader
/// would hold one sample of all its writers together: two bridges' EnvSpecs arriving between two
/// takes would lose one. This many publishers of one latched topic may share a domain.
pub const LATCHED_READER_DEPTH: usize = 64;
/// How long a reliable `publish` may wait for room in the send window before it reports
/// `WouldBlock`. Short: a reader that vanished without leaving (a cut link) keeps the window full
/// until its lease ends, and a long wait would stall the learner for every other bridge.
const RELIABLE_WHEN_FULL: WhenFull = WhenFull::Wait(Duration::from_millis(2));

#[derive(Debug, thiserror::Error)]
pub enum DdsError {
    #[error(
        "invalid DDS domain id {value:?} from {origin}: expected an integer 0..={MAX_DOMAIN_ID}"
    )]
    InvalidDomainId { value: String, origin: String },
    #[error(
        "invalid network address {value:?} in {origin}: expected IP addresses such as 127.0.0.1"
    )]
    InvalidNetwork { value: String, origin: String },
    #[error("cannot create the DDS participant on domain {domain_id}: {reason}")]
    Participant { domain_id: u16, reason: String },
    #[error("invalid ROS name {name:?}: {reason}")]
    InvalidName { name: String, reason: String },
    #[error("cannot create ROS node {name}: {reason}")]
    Node { name: String, reason: String },
    #[error("cannot create the {what} of topic {topic}: {reason}")]
    Endpoint {
        what: &'static str,
        topic: String,
        reason: String,
    },
}

/// Which DDS domain and which local interfaces a participant uses.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DdsOptions {
    pub domain_id: u16,
    /// Local interface addresses used for discovery, multicast and advertised locators.
    pub networks: Vec<IpAddr>,
}

impl Default for DdsOptions {
    fn default() -> Self {
        Self {
            domain_id: 0,
            networks: vec![IpAddr::V4(Ipv4Addr::LOCALHOST)],
        }
    }
}

impl DdsOptions {
    /// `ROS_DOMAIN_ID` (default 0) and `SAC_EO_DDS_NETWORKS` (default 127.0.0.1) from the
    /// environment.
    pub fn from_env() -> Result<Self, DdsError> {
        let mut options = Self::default();
        if let Ok(value) = std::env::var(DOMAIN_ID_ENV) {
            if !value.trim().is_empty() {
                options.domain_id = parse_domain_id(&value, DOMAIN_ID_ENV)?;
            }
        }
        if let Ok(value) = std::env::var(NETWORKS_ENV) {
            if !value.trim().is_empty() {
                options.networks = parse_networks(&value, NETWORKS_ENV)?;
            }
        }
        Ok(options)
    }

    /// The environment's options, overridden by whatever a command line or parameter gave.
    pub fn from_env_with(
        domain_id: Option<u16>,
        networks: Option<Vec<IpAddr>>,
    ) -> Result<Self, DdsError> {
        let mut options = Self::from_env()?;
        if let Some(domain_id) = domain_id {
            options.domain_id = check_domain_id(domain_id, "the command line")?;
        }
        if let Some(networks) = networks {
            options.networks = networks;
        }
        Ok(options)
    }
}

pub fn parse_domain_id(value: &str, origin: &str) -> Result<u16, DdsError> {
    let invalid = || DdsError::InvalidDomainId {
        value: value.to_owned(),
        origin: origin.to_owned(),
    };
    let domain_id: u16 = value.trim().parse().map_err(|_| invalid())?;
    check_domain_id(domain_id, origin)
}

fn check_domain_id(domain_id: u16, origin: &str) -> Result<u16, DdsError> {
    if domain_id > MAX_DOMAIN_ID {
        return Err(DdsError::InvalidDomainId {
            value: domain_id.to_string(),
            origin: origin.to_owned(),
        });
    }
    Ok(domain_id)
}

/// Parses a comma-separated list of interface addresses, e.g. `127.0.0.1,10.0.0.2`.
pub fn parse_networks(value: &str, origin: &str) -> Result<Vec<IpAddr>, DdsError> {
    let networks = value
        .split(',')
        .map(str::trim)
        .filter(|item| !item.is_empty())
        .map(|item| {
            item.parse().map_err(|_| DdsError::InvalidNetwork {
                value: item.to_owned(),
                origin: origin.to_owned(),
            })
        })
        .collect::<Result<Vec<IpAddr>, _>>()?;
    if networks.is_empty() {
        return Err(DdsError::InvalidNetwork {
            value: value.to_owned(),
            origin: origin.to_owned(),
        });
    }
    Ok(networks)
}

/// Reliability, durability and history of one topic, the same on writers and readers so that
/// every pair matches.
pub fn qos(durability: Durability, history: History) -> QosProfile {
    QosProfile::publisher_default()
        .reliability(Reliability::Reliable {
            when_full: RELIABLE_WHEN_FULL,
        })
        .durability(durability)
        .history(history)
}

/// Latched: reliable, transient local, keep last 1, so a late joiner reads the current value.
pub fn latched_qos() -> QosProfile {
    qos(Durability::TransientLocal, History::KeepLast { depth: 1 })
}

/// A reader of a latched topic: keeps the current value of each of its writers.
pub fn latched_reader_qos() -> QosProfile {
    qos(
        Durability::TransientLocal,
        History::KeepLast {
            depth: LATCHED_READER_DEPTH,
        },
    )
}

/// Reliable with a deep history: nothing of the step protocol may be lost under a burst.
pub fn data_qos() -> QosProfile {
    qos(
        Durability::Volatile,
        History::KeepLast {
            depth: DATA_HISTORY_DEPTH,
        },
    )
}

/// Reliable, keep last [`STATUS_HISTORY_DEPTH`].
pub fn status_qos() -> QosProfile {
    qos(
        Durability::Volatile,
        History::KeepLast {
            depth: STATUS_HISTORY_DEPTH,
        },
    )
}

/// One topic of the suite: its ROS name, its message type and its QoS.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicSpec {
    /// ROS 2 topic name, e.g. `/sac_eo/transition`.
    pub name: &'static str,
    /// Short type name inside `sac_eo_msgs`, e.g. `Transition`.
    pub type_name: &'static str,
    pub qos: QosKind,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QosKind {
    Latched,
    Data,
    Status,
}

impl QosKind {
    /// The writers' profile.
    pub fn profile(self) -> QosProfile {
        match self {
            Self::Latched => latched_qos(),
            Self::Data => data_qos(),
            Self::Status => status_qos(),
        }
    }

    /// The readers' profile: the writers' one, except that a latched reader keeps one sample per
    /// writer.
    pub fn reader_profile(self) -> QosProfile {
        match self {
            Self::Latched => latched_reader_qos(),
            Self::Data | Self::Status => self.profile(),
        }
    }
}

impl TopicSpec {
    pub fn ros_type_name(&self) -> String {
        format!("{}/msg/{}", sac_eo_msgs::PACKAGE, self.type_name)
    }

    pub fn dds_topic_name(&self) -> String {
        dds_topic_name(self.name)
    }

    pub fn message_type_name(&self) -> MessageTypeName {
        MessageTypeName::new(sac_eo_msgs::PACKAGE, self.type_name)
    }
}

/// ROS 2 maps topic `/foo` to DDS topic `rt/foo`.
pub fn dds_topic_name(ros_topic: &str) -> String {
    format!("rt/{}", ros_topic.trim_start_matches('/'))
}

/// The ROS topic name of a DDS topic, or `None` for DDS topics that are not ROS topics.
pub fn ros_topic_name(dds_topic: &str) -> Option<String> {
    dds_topic.strip_prefix("rt/").map(|rest| format!("/{rest}"))
}

/// `pkg::msg::dds_::Name_` from `pkg/msg/Name` (also accepts the short `pkg/Name`).
pub fn dds_type_name(ros_type: &str) -> Option<String> {
    let mut parts = ros_type.split('/');
    let (package, kind, name) = match (parts.next(), parts.next(), parts.next(), parts.next()) {
        (Some(package), Some(kind), Some(name), None) => (package, kind, name),
        (Some(package), Some(name), None, None) => (package, "msg", name),
        _ => return None,
    };
    if package.is_empty() || kind.is_empty() || name.is_empty() {
        return None;
    }
    Some(format!("{package}::{kind}::dds_::{name}_"))
}

/// `pkg/msg/Name` from `pkg::msg::dds_::Name_`, or `None` for non-ROS DDS types.
pub fn ros_type_name(dds_type: &str) -> Option<String> {
    let (package_and_kind, name) = dds_type.split_once("::dds_::")?;
    let (package, kind) = package_and_kind.split_once("::")?;
    let name = name.strip_suffix('_')?;
    Some(format!("{package}/{kind}/{name}"))
}

pub const ENV_SPEC: TopicSpec = TopicSpec {
    name: "/sac_eo/env_spec",
    type_name: EnvSpec::NAME,
    qos: QosKind::Latched,
};
pub const OBSERVATION: TopicSpec = TopicSpec {
    name: "/sac_eo/observation",
    type_name: Observation::NAME,
    qos: QosKind::Data,
};
pub const TRANSITION: TopicSpec = TopicSpec {
    name: "/sac_eo/transition",
    type_name: Transition::NAME,
    qos: QosKind::Data,
};
pub const ACTION: TopicSpec = TopicSpec {
    name: "/sac_eo/action",
    type_name: Action::NAME,
    qos: QosKind::Data,
};
pub const LEARNER_STATUS: TopicSpec = TopicSpec {
    name: "/learner/status",
    type_name: LearnerStatus::NAME,
    qos: QosKind::Status,
};
pub const EXPERT_STATE: TopicSpec = TopicSpec {
    name: "/expert/state",
    type_name: ExpertState::NAME,
    qos: QosKind::Data,
};
pub const EPISODE_RETURN: TopicSpec = TopicSpec {
    name: "/expert/episode_return",
    type_name: EpisodeReturn::NAME,
    qos: QosKind::Data,
};

/// Every topic of the suite.
pub const TOPICS: [TopicSpec; 7] = [
    ENV_SPEC,
    OBSERVATION,
    TRANSITION,
    ACTION,
    LEARNER_STATUS,
    EXPERT_STATE,
    EPISODE_RETURN,
];

/// The suite's topic of this ROS name, if it is one.
pub fn known_topic(ros_name: &str) -> Option<TopicSpec> {
    TOPICS.into_iter().find(|topic| topic.name == ros_name)
}

/// One participant with one ROS node on it.
pub struct DdsNode {
    context: Context,
    node: Node,
    options: DdsOptions,
}

impl DdsNode {
    /// Joins the domain on the configured networks and creates node `namespace/name`.
    pub fn new(options: &DdsOptions, namespace: &str, name: &str) -> Result<Self, DdsError> {
        let participant = DomainParticipantBuilder::new(options.domain_id)
            .with_only_networks(options.networks.iter().copied())
            .build()
            .map_err(|error| DdsError::Participant {
                domain_id: options.domain_id,
                reason: error.to_string(),
            })?;
        let context = Context::from_domain_participant(participant).map_err(|error| {
            DdsError::Participant {
                domain_id: options.domain_id,
                reason: error.to_string(),
            }
        })?;
        let node_name = NodeName::new(namespace, name).map_err(|error| DdsError::InvalidName {
            name: format!("{namespace}/{name}"),
            reason: format!("{error:?}"),
        })?;
        // Parameter services and rosout would add a dozen topics per node that nothing here
        // serves; parameters come from the command line and params files instead.
        let mut node = context
            .new_node(
                node_name,
                NodeOptions::new()
                    .enable_rosout(false)
                    .start_parameter_services(false),
            )
            .map_err(|error| DdsError::Node {
                name: format!("{namespace}/{name}"),
                reason: error.to_string(),
            })?;
        start_spinner(&mut node, name)?;
        Ok(Self {
            context,
            node,
            options: options.clone(),
        })
    }

    pub fn options(&self) -> &DdsOptions {
        &self.options
    }

    pub fn context(&self) -> &Context {
        &self.context
    }

    pub fn node(&self) -> &Node {
        &self.node
    }

    fn topic(
        &self,
        ros_name: &str,
        type_name: MessageTypeName,
        qos: &QosProfile,
    ) -> Result<Topic, DdsError> {
        let name = Name::parse(ros_name).map_err(|error| DdsError::InvalidName {
            name: ros_name.to_owned(),
            reason: format!("{error:?}"),
        })?;
        self.node
            .create_topic(&name, type_name, qos)
            .map_err(|error| DdsError::Endpoint {
                what: "topic",
                topic: ros_name.to_owned(),
                reason: error.to_string(),
            })
    }

    /// A typed publisher on one of the suite's topics, with that topic's QoS.
    pub fn publisher<M: Serialize>(&mut self, spec: TopicSpec) -> Result<Publisher<M>, DdsError> {
        self.publisher_named(spec.name, spec)
    }

    /// Like [`publisher`](Self::publisher), on topic `name` (a remapped name of `spec`'s topic).
    pub fn publisher_named<M: Serialize>(
        &mut self,
        name: &str,
        spec: TopicSpec,
    ) -> Result<Publisher<M>, DdsError> {
        let profile = spec.qos.profile();
        let topic = self.topic(name, spec.message_type_name(), &profile)?;
        self.node
            .create_publisher(&topic, Some(profile))
            .map_err(|error| endpoint_error("publisher", name, error))
    }

    /// A typed subscription on one of the suite's topics, with that topic's QoS.
    pub fn subscription<M: DeserializeOwned + 'static>(
        &mut self,
        spec: TopicSpec,
    ) -> Result<Subscription<M>, DdsError> {
        self.subscription_named(spec.name, spec)
    }

    /// Like [`subscription`](Self::subscription), on topic `name` (a remapped name).
    pub fn subscription_named<M: DeserializeOwned + 'static>(
        &mut self,
        name: &str,
        spec: TopicSpec,
    ) -> Result<Subscription<M>, DdsError> {
        let profile = spec.qos.reader_profile();
        let topic = self.topic(name, spec.message_type_name(), &profile)?;
        self.node
            .create_subscription(&topic, Some(profile))
            .map_err(|error| endpoint_error("subscription", name, error))
    }

    /// A reader that hands over each sample's CDR bytes undecoded, for any topic and type.
    pub fn raw_reader(
        &self,
        ros_topic: &str,
        dds_type: &str,
        qos: &QosProfile,
    ) -> Result<RawReader, DdsError> {
        let topic = self.raw_topic(ros_topic, dds_type, qos)?;
        let participant = self.context.domain_participant();
        let policies = QosPolicies::from(qos);
        let subscriber = participant
            .create_subscriber(&policies)
            .map_err(|error| endpoint_error("subscriber", ros_topic, error))?;
        subscriber
            .create_simple_datareader_no_key::<RawCdr, RawCdrAdapter>(&topic, Some(policies))
            .map(RawReader::new)
            .map_err(|error| endpoint_error("raw reader", ros_topic, error))
    }

    /// A writer that publishes already-encoded CDR bytes, for any topic and type.
    pub fn raw_writer(
        &self,
        ros_topic: &str,
        dds_type: &str,
        qos: &QosProfile,
    ) -> Result<RawWriter, DdsError> {
        let topic = self.raw_topic(ros_topic, dds_type, qos)?;
        let participant = self.context.domain_participant();
        let policies = QosPolicies::from(qos);
        let publisher = participant
            .create_publisher(&policies)
            .map_err(|error| endpoint_error("publisher", ros_topic, error))?;
        publisher
            .create_datawriter_no_key::<RawCdr, RawCdrAdapter>(&topic, Some(policies))
            .map(RawWriter::new)
            .map_err(|error| endpoint_error("raw writer", ros_topic, error))
    }

    fn raw_topic(
        &self,
        ros_topic: &str,
        dds_type: &str,
        qos: &QosProfile,
    ) -> Result<Topic, DdsError> {
        // Validates the ROS name the same way typed topics do before it becomes a DDS name.
        Name::parse(ros_topic).map_err(|error| DdsError::InvalidName {
            name: ros_topic.to_owned(),
            reason: format!("{error:?}"),
        })?;
        self.context
            .domain_participant()
            .create_topic(
                dds_topic_name(ros_topic),
                dds_type.to_owned(),
                &QosPolicies::from(qos),
                rustdds::TopicKind::NoKey,
            )
            .map_err(|error| endpoint_error("topic", ros_topic, error))
    }

    /// The participants other than this node's that have a writer on ROS topic `ros_topic`, by
    /// GUID prefix in hex (as [`crate::inputs::Participant`] prints them), sorted.
    pub fn other_writers(&self, ros_topic: &str) -> Vec<String> {
        use rustdds::RTPSEntity as _;
        let participant = self.context.domain_participant();
        let own = participant.guid().prefix;
        let dds_topic = dds_topic_name(ros_topic);
        let mut others: Vec<String> = participant
            .discovered_writers()
            .into_iter()
            .filter(|writer| writer.publication_topic_data.topic_name == dds_topic)
            .map(|writer| writer.writer_proxy.remote_writer_guid.prefix)
            .filter(|prefix| *prefix != own)
            .map(|prefix| prefix.as_ref().iter().map(|b| format!("{b:02x}")).collect())
            .collect();
        others.sort();
        others.dedup();
        others
    }

    /// Every ROS topic some discovered remote (or local) writer or reader uses.
    pub fn discovered_endpoints(&self) -> Vec<DiscoveredEndpoint> {
        let participant = self.context.domain_participant();
        let writers = participant.discovered_writers().into_iter().map(|writer| {
            let data = writer.publication_topic_data;
            DiscoveredEndpoint {
                dds_topic: data.topic_name.clone(),
                dds_type: data.type_name.clone(),
                kind: EndpointKind::Writer,
                reliable: matches!(
                    data.reliability,
                    Some(rustdds::policy::Reliability::Reliable { .. })
                ),
                transient_local: !matches!(
                    data.durability,
                    None | Some(rustdds::policy::Durability::Volatile)
                ),
            }
        });
        let readers = participant.discovered_readers().into_iter().map(|reader| {
            let data = reader.subscription_topic_data;
            let qos = data.qos();
            DiscoveredEndpoint {
                dds_topic: data.topic_name().clone(),
                dds_type: data.type_name().clone(),
                kind: EndpointKind::Reader,
                reliable: matches!(
                    qos.reliability(),
                    Some(rustdds::policy::Reliability::Reliable { .. })
                ),
                transient_local: !matches!(
                    qos.durability(),
                    None | Some(rustdds::policy::Durability::Volatile)
                ),
            }
        });
        writers.chain(readers).collect()
    }
}

/// The spinner tracks which remote readers and writers match this node's endpoints (what
/// `wait_for_subscription` and the match counts read); it stops when the node is dropped.
fn start_spinner(node: &mut Node, name: &str) -> Result<(), DdsError> {
    let spinner = node.spinner().map_err(|error| DdsError::Node {
        name: name.to_owned(),
        reason: format!("cannot create its spinner: {error}"),
    })?;
    let thread_name = format!("{name}-spinner");
    std::thread::Builder::new()
        .name(thread_name.clone())
        .spawn(move || {
            if let Err(error) = smol::block_on(spinner.spin()) {
                tracing::warn!("{thread_name} stopped: {error}");
            }
        })
        .map_err(|error| DdsError::Node {
            name: name.to_owned(),
            reason: format!("cannot start its spinner thread: {error}"),
        })?;
    Ok(())
}

fn endpoint_error(what: &'static str, topic: &str, error: impl std::fmt::Display) -> DdsError {
    DdsError::Endpoint {
        what,
        topic: topic.to_owned(),
        reason: error.to_string(),
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EndpointKind {
    Writer,
    Reader,
}

/// A writer or reader seen through DDS discovery.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DiscoveredEndpoint {
    pub dds_topic: String,
    pub dds_type: String,
    pub kind: EndpointKind,
    pub reliable: bool,
    pub transient_local: bool,
}

/// The QoS a reader needs to match every one of these writers, as `ros2 topic echo` picks it:
/// best effort if any writer is best effort, transient local only if all writers are.
pub fn reader_qos_matching(writers: &[&DiscoveredEndpoint], fallback: QosProfile) -> QosProfile {
    if writers.is_empty() {
        return fallback;
    }
    let reliable = writers.iter().all(|writer| writer.reliable);
    let transient_local = writers.iter().all(|writer| writer.transient_local);
    let profile = qos(
        if transient_local {
            Durability::TransientLocal
        } else {
            Durability::Volatile
        },
        History::KeepLast {
            depth: DATA_HISTORY_DEPTH,
        },
    );
    if reliable {
        profile
    } else {
        profile.reliability(Reliability::BestEffort)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ros_and_dds_names_map_both_ways() {
        assert_eq!(dds_topic_name("/sac_eo/transition"), "rt/sac_eo/transition");
        assert_eq!(
            ros_topic_name("rt/sac_eo/transition").as_deref(),
            Some("/sac_eo/transition")
        );
        assert_eq!(ros_topic_name("DCPSParticipant"), None);
        assert_eq!(
            dds_type_name("sac_eo_msgs/msg/Transition").as_deref(),
            Some("sac_eo_msgs::msg::dds_::Transition_")
        );
        assert_eq!(
            dds_type_name("std_msgs/String").as_deref(),
            Some("std_msgs::msg::dds_::String_")
        );
        assert_eq!(dds_type_name("Transition"), None);
        assert_eq!(
            ros_type_name("sac_eo_msgs::msg::dds_::Transition_").as_deref(),
            Some("sac_eo_msgs/msg/Transition")
        );
        assert_eq!(ros_type_name("ParticipantEntitiesInfo"), None);
    }

    #[test]
    fn topic_specs_agree_with_the_message_crate() {
        for spec in TOPICS {
            let type_name = spec.ros_type_name();
            assert!(
                sac_eo_msgs::all_definitions()
                    .iter()
                    .any(|(name, _)| *name == type_name),
                "{} has no message {type_name}",
                spec.name
            );
        }
        assert_eq!(
            TRANSITION.message_type_name().dds_msg_type(),
            Transition::dds_type_name()
        );
        assert_eq!(
            ENV_SPEC.qos.profile().durability,
            Durability::TransientLocal
        );
        assert_eq!(
            ENV_SPEC.qos.profile().history,
            History::KeepLast { depth: 1 }
        );
        assert_eq!(
            ENV_SPEC.qos.reader_profile().history,
            History::KeepLast {
                depth: LATCHED_READER_DEPTH
            }
        );
        assert!(matches!(
            ACTION.qos.profile().reliability,
            Reliability::Reliable { .. }
        ));
        assert_eq!(known_topic("/learner/status"), Some(LEARNER_STATUS));
        assert_eq!(known_topic("/chatter"), None);
    }

    #[test]
    fn domain_ids_and_networks_are_validated() {
        assert_eq!(parse_domain_id(" 21 ", "test").unwrap(), 21);
        let error = parse_domain_id("300", "ROS_DOMAIN_ID").unwrap_err();
        assert!(
            error.to_string().contains("\"300\" from ROS_DOMAIN_ID"),
            "{error}"
        );
        assert!(parse_domain_id("x", "test").is_err());
        assert_eq!(
            parse_networks("127.0.0.1, 10.1.0.2", "test").unwrap(),
            vec![
                IpAddr::V4(Ipv4Addr::LOCALHOST),
                IpAddr::V4(Ipv4Addr::new(10, 1, 0, 2))
            ]
        );
        let error = parse_networks("127.0.0.1,eth0", "SAC_EO_DDS_NETWORKS").unwrap_err();
        assert!(error.to_string().contains("\"eth0\""), "{error}");
        assert!(parse_networks(" , ", "test").is_err());
        assert_eq!(
            DdsOptions::default().networks,
            vec![IpAddr::V4(Ipv4Addr::LOCALHOST)]
        );
    }

    #[test]
    fn reader_qos_follows_the_weakest_writer() {
        let endpoint = |reliable, transient_local| DiscoveredEndpoint {
            dds_topic: "rt/x".into(),
            dds_type: "t".into(),
            kind: EndpointKind::Writer,
            reliable,
            transient_local,
        };
        let latched = endpoint(true, true);
        let volatile = endpoint(true, false);
        let best_effort = endpoint(false, false);
        let chosen = reader_qos_matching(&[&latched], data_qos());
        assert_eq!(chosen.durability, Durability::TransientLocal);
        let chosen = reader_qos_matching(&[&latched, &volatile], data_qos());
        assert_eq!(chosen.durability, Durability::Volatile);
        assert!(matches!(chosen.reliability, Reliability::Reliable { .. }));
        let chosen = reader_qos_matching(&[&volatile, &best_effort], data_qos());
        assert_eq!(chosen.reliability, Reliability::BestEffort);
        assert_eq!(reader_qos_matching(&[], status_qos()), status_qos());
    }
}
