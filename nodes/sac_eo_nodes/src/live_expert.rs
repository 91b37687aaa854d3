//! Live expert input from any ROS topics through a mapping file (the learner's
//! `expert_live_mapping`): the mapping's topics are read as raw CDR, decoded with their
//! definitions (as `topic echo` finds them), and turned into expert trajectories by the bags
//! crate's [`bags::Assembler`], the same code that reads a bag with `expert_bag`/`bag states`.
//!
//! A driver publishes forever, so a live trajectory ends as a recording's episode does (the
//! mapping's `[episodes]`: `states` per trajectory, a `gap_s` without reference samples, an
//! episode field or topic); a live mapping must say one of them. Sample times are the reception
//! times, like a bag's log times. A sample that does not decode, or whose values do not fit the
//! mapping (a `JointState` without one of the named joints, an index past a sequence's end), is
//! counted in `dropped_expert_states` and logged once per topic with the topic and field; it
//! never stops the learner.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

use bags::states::Fit;
use bags::{Assembler, Mapping, MessageType, StatesError};

use crate::dds::{self, DdsNode, EndpointKind};
use crate::raw::RawReader;

#[derive(Debug, thiserror::Error)]
pub enum LiveMappingError {
    #[error(transparent)]
    Mapping(#[from] StatesError),
    #[error(
        "{}: a live expert input never ends a trajectory by itself: give [episodes] states (states \
         per trajectory) or gap_s (a pause), or an episode field or topic",
        .0.display()
    )]
    NoEpisodeEnd(PathBuf),
}

/// A trajectory for the core: its name (mapping file and number) and its states.
pub type NamedTrajectory = (String, Vec<Vec<f32>>);

/// One mapped topic as the live input sees it.
struct LiveTopic {
    name: String,
    /// The ROS type and its definition, once a publisher announced it.
    ty: Option<(String, Arc<MessageType>)>,
    /// Why this topic's samples cannot be used (no definition, fields that do not exist in its
    /// type): each is dropped.
    unusable: Option<String>,
    /// A bad sample of this topic was logged already.
    warned: bool,
}

/// The DDS-free part: samples in, trajectories out.
pub struct LiveAssembly {
    path: PathBuf,
    assembler: Assembler,
    topics: Vec<LiveTopic>,
    /// Bad samples not yet handed to the status.
    dropped: u64,
    /// Trajectories handed over so far (they are named by their number).
    trajectories: u64,
}

impl LiveAssembly {
    /// Reads and checks a mapping file for live use.
    pub fn from_file(path: &Path) -> Result<Self, LiveMappingError> {
        let mapping = Mapping::from_file(path)?;
        let episodes = &mapping.episodes;
        if episodes.states.is_none()
            && episodes.gap_s.is_none()
            && episodes.field.is_none()
            && episodes.topic.is_none()
        {
            return Err(LiveMappingError::NoEpisodeEnd(path.to_path_buf()));
        }
        let assembler = Assembler::new(&mapping);
        let topics = assembler
            .topics()
            .into_iter()
            .map(|name| LiveTopic {
                name,
                ty: None,
                unusable: None,
                warned: false,
            })
            .collect();
        Ok(Self {
            path: path.to_path_buf(),
            assembler,
            topics,
            dropped: 0,
            trajectories: 0,
        })
    }

    /// The topics the mapping reads, each once.
    pub fn topic_names(&self) -> Vec<String> {
        self.topics.iter().map(|t| t.name.clone()).collect()
    }

    fn topic_mut(&mut self, topic: &str) -> Option<&mut LiveTopic> {
        self.topics.iter_mut().find(|t| t.name == topic)
    }

    /// The topic's type as its publishers announce it (`pkg/msg/Name`), its definition looked
    /// up as `topic echo` does; `Err` (logged) when none is found: its samples are dropped.
    pub fn set_type(
        &mut self,
        topic: &str,
        ros_type: &str,
        msg_paths: &[PathBuf],
    ) -> Result<(), String> {
        let path = self.path.clone();
        let Some(entry) = self.topic_mut(topic) else {
            return Err(format!("{topic} is not a topic of {}", path.display()));
        };
        match crate::echo::message_type_with(ros_type, msg_paths) {
            Ok(ty) => {
                entry.ty = Some((ros_type.to_owned(), ty));
                Ok(())
            }
            Err(error) => {
                let problem = format!(
                    "no definition of {ros_type} (give its package with expert_msg_path or \
                     AMENT_PREFIX_PATH): {error}"
                );
                tracing::error!(
                    "live expert input {}: topic {topic}: {problem}; its samples are dropped",
                    path.display()
                );
                entry.unusable = Some(problem.clone());
                Err(problem)
            }
        }
    }

    fn drop_sample(&mut self, topic: &str, field: Option<&str>, reason: &str) {
        self.dropped += 1;
        let path = self.path.clone();
        if let Some(entry) = self.topic_mut(topic) {
            if !entry.warned {
                entry.warned = true;
                let field = field.map_or(String::new(), |f| format!(", field `{f}`"));
                tracing::warn!(
                    "live expert input {}: topic {topic}{field}: {reason}; such samples are \
                     dropped and counted in dropped_expert_states (logged once per topic)",
                    path.display()
                );
            }
        }
    }

    /// One sample of `topic` (CDR with its 4-byte encapsulation header) received at
    /// `received_ns` (nanoseconds since the Unix epoch, the clock of [`Self::advance`]).
    pub fn add_sample(&mut self, topic: &str, received_ns: u64, serialized: &[u8]) {
        let Some(entry) = self.topics.iter().find(|t| t.name == topic) else {
            return;
        };
        if let Some(problem) = entry.unusable.clone() {
            self.drop_sample(topic, None, &problem);
            return;
        }
        let Some((ros_type, ty)) = entry.ty.clone() else {
            self.drop_sample(topic, None, "a sample before its type was known");
            return;
        };
        let message = match bags::decode(&ty, serialized) {
            Ok(message) => message,
            Err(error) => {
                let reason = format!(
                    "a {} byte sample does not decode as {ros_type}: {error}",
                    serialized.len()
                );
                self.drop_sample(topic, None, &reason);
                return;
            }
        };
        if !self.assembler.is_compiled(topic) {
            // The first sample sizes open slices of sequences, as a bag's first message does.
            if let Err(error) = self
                .assembler
                .compile(topic, &ty, Some(&message), &self.path)
            {
                let problem = format!("the mapping does not fit {ros_type}: {error}");
                tracing::error!(
                    "live expert input {}: topic {topic}: {problem}; its samples are dropped",
                    self.path.display()
                );
                if let Some(entry) = self.topic_mut(topic) {
                    entry.unusable = Some(problem.clone());
                    entry.warned = true;
                }
                self.dropped += 1;
                return;
            }
        }
        match self.assembler.add_message(topic, received_ns, &message) {
            Ok(Fit::Sample | Fit::NoSample) => {}
            Ok(Fit::Partial { field }) => {
                self.drop_sample(topic, Some(&field), "a sample without the selected element");
            }
            Err(StatesError::Field { field, reason, .. }) => {
                self.drop_sample(topic, Some(&field), &reason);
            }
            Err(other) => self.drop_sample(topic, None, &other.to_string()),
        }
    }

    /// Trajectories that ended with everything received up to `watermark_ns`, each named by
    /// the mapping file and its number, as f32 states for the core.
    pub fn advance(&mut self, watermark_ns: u64) -> Vec<NamedTrajectory> {
        self.assembler
            .advance(watermark_ns)
            .into_iter()
            .map(|trajectory| {
                let name = format!(
                    "live expert input {} trajectory {}",
                    self.path.display(),
                    self.trajectories
                );
                self.trajectories += 1;
                (name, trajectory.states_f32())
            })
            .collect()
    }

    /// Bad samples since the last call.
    pub fn take_dropped(&mut self) -> u64 {
        std::mem::take(&mut self.dropped)
    }

    /// States of the trajectory still open (not in D^e).
    pub fn open_states(&self) -> usize {
        self.assembler.open_states()
    }

    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// Nanoseconds since the Unix epoch of a DDS timestamp (RTPS `Time_t`: seconds and 2^-32 s).
pub fn timestamp_ns(timestamp: rustdds::Timestamp) -> u64 {
    let ticks = timestamp.to_ticks();
    (ticks >> 32) * 1_000_000_000 + (((ticks & 0xffff_ffff) * 1_000_000_000) >> 32)
}

/// How often topics without a reader are looked for in discovery.
const DISCOVERY_POLL: Duration = Duration::from_millis(200);

/// The DDS side: a raw reader per mapped topic, created once a publisher of it is discovered
/// (its announced type names the definition; the reader's QoS follows the writers' as
/// `topic echo`'s does).
pub struct LiveExpertInput {
    pub assembly: LiveAssembly,
    readers: HashMap<String, RawReader>,
    msg_paths: Vec<PathBuf>,
    next_discovery: Instant,
}

impl LiveExpertInput {
    pub fn new(assembly: LiveAssembly, msg_paths: Vec<PathBuf>) -> Self {
        Self {
            assembly,
            readers: HashMap::new(),
            msg_paths,
            next_discovery: Instant::now(),
        }
    }

    /// Subscribes to topics whose publishers appeared, takes every waiting sample, and returns
    /// the trajectories that ended; `Ok(true)` in the second place when something arrived.
    pub fn poll(&mut self, node: &DdsNode) -> anyhow::Result<(Vec<NamedTrajectory>, bool)> {
        let now = Instant::now();
        let names = self.assembly.topic_names();
        if self.readers.len() < names.len() && now >= self.next_discovery {
            self.next_discovery = now + DISCOVERY_POLL;
            let endpoints = node.discovered_endpoints();
            let missing: Vec<&String> = names
                .iter()
                .filter(|t| !self.readers.contains_key(*t))
                .collect();
            for topic in missing {
                let dds_topic = dds::dds_topic_name(topic);
                let writers: Vec<_> = endpoints
                    .iter()
                    .filter(|e| e.kind == EndpointKind::Writer && e.dds_topic == dds_topic)
                    .collect();
                let Some(writer) = writers.first() else {
                    continue;
                };
                let known = dds::known_topic(topic);
                let ros_type = match known {
                    Some(spec) => spec.ros_type_name(),
                    None => match dds::ros_type_name(&writer.dds_type) {
                        Some(name) => name,
                        None => continue,
                    },
                };
                let dds_type = dds::dds_type_name(&ros_type).unwrap_or(writer.dds_type.clone());
                // A topic without a definition still gets a reader: its samples are counted.
                let _ = self.assembly.set_type(topic, &ros_type, &self.msg_paths);
                let fallback = known.map_or_else(dds::data_qos, |spec| spec.qos.reader_profile());
                let qos = dds::reader_qos_matching(&writers, fallback);
                let reader = node.raw_reader(topic, &dds_type, &qos)?;
                eprintln!(
                    "learner: live expert input from {topic} [{ros_type}] through {}",
                    self.assembly.path().display()
                );
                self.readers.insert(topic.clone(), reader);
            }
        }
        let mut arrived = false;
        for (topic, reader) in &self.readers {
            while let Some((sample, received)) = reader.take_received()? {
                arrived = true;
                self.assembly
                    .add_sample(topic, timestamp_ns(received), &sample.to_serialized());
            }
        }
        // Everything received until now is in: reference times up to now - tolerance_s are
        // assembled.
        let watermark = timestamp_ns(rustdds::Timestamp::now());
        Ok((self.assembly.advance(watermark), arrived))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const JOINTS: [&str; 3] = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint"];

    /// A folder of its own under the temporary directory, removed at drop.
    struct Scratch(PathBuf);

    impl Scratch {
        fn new() -> Self {
            use std::sync::atomic::{AtomicU32, Ordering};
            static NEXT: AtomicU32 = AtomicU32::new(0);
            let dir = std::env::temp_dir().join(format!(
                "live-expert-{}-{}",
                std::process::id(),
                NEXT.fetch_add(1, Ordering::Relaxed)
            ));
            std::fs::create_dir_all(&dir).unwrap();
            Self(dir)
        }

        fn path(&self) -> &Path {
            &self.0
        }
    }

    impl Drop for Scratch {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    fn mapping(dir: &Path, text: &str) -> PathBuf {
        let path = dir.join("arm.toml");
        std::fs::write(&path, text).unwrap();
        path
    }

    const ARM: &str =
        "[episodes]\nstates = 4\ngap_s = 0.5\n\n[[state]]\ntopic = \"/joint_states\"\n\
        fields = [\"position[name=shoulder_pan_joint]\", \"position[name=shoulder_lift_joint]\", \
        \"velocity[name=elbow_joint]\"]\n";

    /// A JointState with the joints in `order`, position = 10 * step + joint index, velocity =
    /// -(joint index); `names` overrides the name list.
    fn joint_state(step: u32, order: [usize; 3], names: Option<Vec<&str>>) -> Vec<u8> {
        let ty = bags::builtin_type("sensor_msgs/msg/JointState").unwrap();
        let names: Vec<&str> = names.unwrap_or_else(|| order.iter().map(|&k| JOINTS[k]).collect());
        let position: Vec<f64> = order
            .iter()
            .map(|&k| f64::from(step) * 10.0 + k as f64)
            .collect();
        let velocity: Vec<f64> = order.iter().map(|&k| -(k as f64)).collect();
        let json = serde_json::json!({
            "header": {"stamp": {"sec": step, "nanosec": 0}, "frame_id": ""},
            "name": names,
            "position": position,
            "velocity": velocity,
            "effort": [],
        });
        let message = bags::Message::from_json(&ty, &json).unwrap();
        bags::encode(&message, false).unwrap()
    }

    fn assembly(text: &str) -> (Scratch, LiveAssembly) {
        let tmp = Scratch::new();
        let path = mapping(tmp.path(), text);
        let mut live = LiveAssembly::from_file(&path).unwrap();
        assert_eq!(live.topic_names(), ["/joint_states"]);
        live.set_type("/joint_states", "sensor_msgs/msg/JointState", &[])
            .unwrap();
        (tmp, live)
    }

    const MS: u64 = 1_000_000;

    #[test]
    fn joint_states_in_any_order_make_trajectories_of_the_mapping_length() {
        let (_tmp, mut live) = assembly(ARM);
        let orders = [[0, 1, 2], [2, 0, 1], [1, 2, 0], [2, 1, 0]];
        let mut out = Vec::new();
        for step in 0..10u32 {
            let t = 1_000 * MS + u64::from(step) * 10 * MS;
            live.add_sample(
                "/joint_states",
                t,
                &joint_state(step, orders[step as usize % 4], None),
            );
            out.extend(live.advance(t));
        }
        // The reference is /joint_states itself: each state is assembled once the watermark
        // is past it by the tolerance (50 ms by default).
        out.extend(live.advance(1_000 * MS + 150 * MS));
        assert_eq!(out.len(), 2, "two full trajectories of 4 states");
        assert_eq!(live.open_states(), 2);
        for (k, (name, states)) in out.iter().enumerate() {
            assert!(
                name.ends_with(&format!("arm.toml trajectory {k}")),
                "{name}"
            );
            assert_eq!(states.len(), 4);
            for (i, state) in states.iter().enumerate() {
                let step = (4 * k + i) as f32;
                assert_eq!(state, &[step * 10.0, step * 10.0 + 1.0, -2.0]);
            }
        }
        // A pause over gap_s ends the open trajectory of 2 states.
        let tail = live.advance(1_000 * MS + 90 * MS + 501 * MS);
        assert_eq!(tail.len(), 1);
        assert_eq!(tail[0].1.len(), 2);
        assert_eq!(live.take_dropped(), 0);
    }

    #[test]
    fn bad_samples_are_counted_and_the_rest_goes_on() {
        let (_tmp, mut live) = assembly(ARM);
        let t = |step: u64| 1_000 * MS + step * 10 * MS;
        live.add_sample("/joint_states", t(0), &joint_state(0, [0, 1, 2], None));
        // Without elbow_joint: some of the selected joints, not all.
        live.add_sample(
            "/joint_states",
            t(1),
            &joint_state(
                1,
                [0, 1, 2],
                Some(vec!["shoulder_pan_joint", "shoulder_lift_joint", "wrist"]),
            ),
        );
        // Not a JointState: does not decode.
        live.add_sample("/joint_states", t(2), &[0, 1, 0, 0, 1]);
        // Four names, three positions: the selected element is past the array's end.
        live.add_sample(
            "/joint_states",
            t(3),
            &joint_state(
                3,
                [0, 1, 2],
                Some(vec![
                    "x",
                    "shoulder_pan_joint",
                    "shoulder_lift_joint",
                    "elbow_joint",
                ]),
            ),
        );
        assert_eq!(live.take_dropped(), 3);
        for step in 4..7 {
            live.add_sample(
                "/joint_states",
                t(step),
                &joint_state(step as u32, [1, 0, 2], None),
            );
        }
        let out = live.advance(t(6) + 100 * MS);
        assert_eq!(out.len(), 1);
        let steps: Vec<f32> = out[0].1.iter().map(|s| s[0] / 10.0).collect();
        assert_eq!(steps, [0.0, 4.0, 5.0, 6.0], "the bad samples are no states");
        assert_eq!(live.take_dropped(), 0, "counted once");
    }

    #[test]
    fn a_mapping_that_does_not_fit_the_type_drops_every_sample() {
        let (_tmp, mut live) =
            assembly("[episodes]\nstates = 3\n[[state]]\ntopic = \"/joint_states\"\nfields = [\"positon[0]\"]\n");
        for step in 0..3 {
            live.add_sample(
                "/joint_states",
                step * 10 * MS,
                &joint_state(step as u32, [0, 1, 2], None),
            );
        }
        assert!(live.advance(u64::MAX).is_empty());
        assert_eq!(live.take_dropped(), 3);
    }

    #[test]
    fn a_live_mapping_must_end_its_trajectories() {
        let tmp = Scratch::new();
        let path = mapping(
            tmp.path(),
            "[[state]]\ntopic = \"/joint_states\"\nfields = [\"position[0]\"]\n",
        );
        let error = LiveAssembly::from_file(&path).err().unwrap().to_string();
        assert!(error.contains("[episodes] states"), "{error}");
        assert!(error.contains("arm.toml"), "{error}");
    }

    #[test]
    fn dds_timestamps_convert_to_unix_nanoseconds() {
        let now = rustdds::Timestamp::now();
        let ns = timestamp_ns(now);
        let system = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap()
            .as_nanos() as u64;
        assert!(system.abs_diff(ns) < 1_000_000_000, "{ns} vs {system}");
    }
}
