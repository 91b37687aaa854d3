//! Expert state extraction from a bag written by the crate: alignment, episodes, scaling, errors.

mod common;

use bags::{load_expert_states, Compression, StatesError};
use common::write_robot_bag;

fn mapping(dir: &std::path::Path, name: &str, text: &str) -> std::path::PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

const MAPPING: &str = r#"
[alignment]
reference = "/joint_states"
method = "nearest"
tolerance_s = 0.005

[episodes]
gap_s = 0.5

[[state]]
topic = "/joint_states"
fields = ["position[0:6]", "velocity[0:2]"]

[[state]]
topic = "/odom"
fields = ["pose.pose.position.z", "twist.twist.linear.x"]
scale = [1.0, 0.5]
offset = [-0.5, 0.0]
"#;

#[test]
fn two_episodes_of_aligned_scaled_states() {
    let tmp = tempfile::tempdir().unwrap();
    let bag = write_robot_bag(&tmp.path().join("robot"), 20, Compression::Zstd);
    let map = mapping(tmp.path(), "map.toml", MAPPING);
    let states = load_expert_states(&bag, &map).unwrap();
    assert_eq!(states.dimension_names.len(), 10);
    assert_eq!(states.dimension_names[0], "/joint_states:position[0]");
    assert_eq!(states.dimension_names[9], "/odom:twist.twist.linear.x");
    assert_eq!(states.summary.episodes, 2);
    assert_eq!(states.summary.states_per_episode, vec![20, 20]);
    assert_eq!(states.summary.transitions, 38);
    let tr = &states.trajectories[1];
    let (s, next) = tr.transitions().nth(3).unwrap();
    // step 3: position[k] = 3 + 0.1k, velocity = -k, z - 0.5 = 3, 0.5 * (2 * 3) = 3.
    assert_eq!(s[0], 3.0);
    assert_eq!(&s[6..], &[0.0, -1.0, 3.0, 3.0]);
    assert_eq!(next[8], 4.0);
    assert!((states.summary.mean[8] - 9.5).abs() < 1e-12);
}

#[test]
fn yaml_mapping_with_previous_sample_needs_the_tolerance() {
    let tmp = tempfile::tempdir().unwrap();
    let bag = write_robot_bag(&tmp.path().join("robot"), 10, Compression::Lz4);
    // /odom lags /joint_states by 2 ms: "previous" finds the odom sample of the step before.
    let text = "alignment: {reference: /joint_states, method: previous, tolerance_s: 0.009}\n\
                state:\n  - {topic: /joint_states, fields: ['position[6]']}\n  - {topic: /odom, fields: [pose.pose.position.z]}\n";
    let states = load_expert_states(&bag, mapping(tmp.path(), "m.yaml", text)).unwrap();
    // First step of each episode has no earlier odom within 9 ms: skipped, the rest is one run.
    assert_eq!(states.summary.unaligned_steps, 2);
    assert_eq!(states.summary.states_per_episode, vec![9, 9]);
    assert_eq!(states.trajectories[0].states[0], vec![1.6, 0.5]);
}

#[test]
fn mapping_errors_name_the_topic_and_field() {
    let tmp = tempfile::tempdir().unwrap();
    let bag = write_robot_bag(&tmp.path().join("robot"), 5, Compression::Zstd);
    let cases = [
        (
            "[[state]]\ntopic = \"/odom\"\nfields = [\"pose.pose.positon.z\"]\n",
            "field `positon` does not exist in geometry_msgs/msg/Pose",
        ),
        (
            "[[state]]\ntopic = \"/joint_states\"\nfields = [\"position[7]\"]\n",
            "index 7 out of range: the array has 7 elements",
        ),
        (
            "[[state]]\ntopic = \"/joint_states\"\nfields = [\"position[0:9]\"]\n",
            "slice [0:9] out of range",
        ),
        (
            "[[state]]\ntopic = \"/nope\"\nfields = [\"x\"]\n",
            "topic /nope is not in the bag",
        ),
        (
            "[[state]]\ntopic = \"/odom\"\nfields = [\"child_frame_id\"]\n",
            "is a string, not a number",
        ),
        (
            "[[state]]\ntopic = \"/odom\"\nfields = [\"pose.covariance[36]\"]\n",
            "index 36 out of range: `covariance` has 36 elements",
        ),
        (
            "[[state]]\ntopic = \"/odom\"\nfields = [\"x\"]\nscale = [1.0, 2.0]\n",
            "does not exist",
        ),
        (
            "[[state]]\ntopic = \"/odom\"\nfield = [\"x\"]\n",
            "unknown field `field`",
        ),
    ];
    for (text, expected) in cases {
        let err = load_expert_states(&bag, mapping(tmp.path(), "bad.toml", text)).unwrap_err();
        let line = err.to_string();
        assert!(line.contains(expected), "{line}");
        assert!(!line.contains('\n'), "one line: {line}");
        if let StatesError::Field { topic, .. } = &err {
            assert_eq!(topic, "/joint_states");
        }
    }
}

/// /expert/state (sac_eo_msgs/ExpertState) at 10 ms steps, three episodes of `len` states with
/// no pause between them, and /episode_start (std_msgs/Empty) at each episode's first state.
fn expert_bag(dir: &std::path::Path, len: u64) -> std::path::PathBuf {
    use bags::{builtin_type, BagWriter, Message, Qos, WriterOptions};
    use serde_json::json;
    let mut writer = BagWriter::create(dir.join("expert"), WriterOptions::default()).unwrap();
    let state_type = builtin_type("sac_eo_msgs/msg/ExpertState").unwrap();
    let empty_type = builtin_type("std_msgs/msg/Empty").unwrap();
    let states = writer
        .add_topic_type("/expert/state", &state_type, &[Qos::reliable(10)])
        .unwrap();
    let starts = writer
        .add_topic_type("/episode_start", &empty_type, &[Qos::reliable(10)])
        .unwrap();
    for episode in 0..3u64 {
        for step in 0..len {
            let t = 1_000_000_000 + (episode * len + step) * common::STEP;
            if step == 0 {
                writer
                    .write(starts, t - 1, &Message::default_for(&empty_type))
                    .unwrap();
            }
            let msg = Message::from_json(
                &state_type,
                &json!({"episode": episode, "step": step, "state": [step as f64, episode as f64, -1.0, 7.0], "terminal": step + 1 == len}),
            )
            .unwrap();
            writer.write(states, t, &msg).unwrap();
        }
    }
    writer.finish().unwrap()
}

#[test]
fn episode_boundaries_from_a_field_or_a_topic() {
    let tmp = tempfile::tempdir().unwrap();
    let bag = expert_bag(tmp.path(), 5);
    let by_field = "[episodes]\nfield = { topic = \"/expert/state\", field = \"episode\" }\n\n\
                    [[state]]\ntopic = \"/expert/state\"\nfields = [\"state[0:2]\"]\nscale = 2.0\n";
    let by_topic = "[episodes]\ntopic = \"/episode_start\"\n\n\
                    [[state]]\ntopic = \"/expert/state\"\nfields = [\"state[0:2]\"]\nscale = 2.0\n";
    let none = "[[state]]\ntopic = \"/expert/state\"\nfields = [\"state[0:2]\"]\n";
    for (name, text, episodes) in [
        ("f.toml", by_field, 3),
        ("t.toml", by_topic, 3),
        ("n.toml", none, 1),
    ] {
        let states = load_expert_states(&bag, mapping(tmp.path(), name, text)).unwrap();
        assert_eq!(states.summary.episodes, episodes, "{name}");
        if episodes == 3 {
            assert_eq!(states.summary.states_per_episode, vec![5, 5, 5]);
            assert_eq!(states.trajectories[2].states[4], vec![8.0, 4.0]);
            assert_eq!(states.summary.transitions, 12);
        }
    }
}

#[test]
fn compact_mapping_keeps_file_order() {
    let tmp = tempfile::tempdir().unwrap();
    let bag = write_robot_bag(&tmp.path().join("robot"), 10, Compression::Zstd);
    let yaml = "state:\n  /odom: pose.pose.position.z, twist.twist.linear.x\n  /joint_states: [\"position[0:6]\", \"velocity[0:6]\"]\n\
                alignment: {reference: /joint_states, tolerance_s: 0.005}\n";
    let toml = "[state]\n\"/odom\" = \"pose.pose.position.z, twist.twist.linear.x\"\n\"/joint_states\" = [\"position[0:6]\", \"velocity[0:6]\"]\n\n\
                [alignment]\nreference = \"/joint_states\"\ntolerance_s = 0.005\n";
    for (name, text) in [("c.yaml", yaml), ("c.toml", toml)] {
        let states = load_expert_states(&bag, mapping(tmp.path(), name, text)).unwrap();
        assert_eq!(states.dimension_names.len(), 14, "{name}");
        assert_eq!(states.dimension_names[0], "/odom:pose.pose.position.z");
        assert_eq!(states.dimension_names[2], "/joint_states:position[0]");
        // No boundary configured: one episode across the pause.
        assert_eq!(states.summary.states_per_episode, vec![20]);
    }
}

/// The live path's use of the assembly: messages in log-time order across topics, each
/// followed by `advance` to its time, give exactly the bag path's trajectories.
#[test]
fn streaming_assembly_equals_the_bag_path() {
    let tmp = tempfile::tempdir().unwrap();
    let bag_path = write_robot_bag(&tmp.path().join("robot"), 20, Compression::Zstd);
    for (name, text) in [
        ("gap.toml", MAPPING.to_string()),
        (
            "states.toml",
            MAPPING.replace("gap_s = 0.5", "gap_s = 0.5\nstates = 7"),
        ),
    ] {
        let map = mapping(tmp.path(), name, &text);
        let batch = load_expert_states(&bag_path, &map).unwrap();
        let bag = bags::Bag::open(&bag_path).unwrap();
        let parsed = bags::Mapping::from_file(&map).unwrap();
        let mut assembler = bags::Assembler::new(&parsed);
        let topics = assembler.topics();
        let mut types = std::collections::HashMap::new();
        for topic in &topics {
            let index = bag.topics().iter().position(|t| &t.name == topic).unwrap();
            types.insert(topic.clone(), bag.message_type(index).unwrap().ty);
        }
        let mut streamed = Vec::new();
        for m in bag.messages(&bags::MessageFilter::topics(topics.clone())) {
            let ty = &types[&m.topic.name];
            let message = bags::decode(ty, m.data).unwrap();
            if !assembler.is_compiled(&m.topic.name) {
                assembler
                    .compile(&m.topic.name, ty, Some(&message), &map)
                    .unwrap();
            }
            assembler
                .add_message(&m.topic.name, m.log_time_ns, &message)
                .unwrap();
            streamed.extend(assembler.advance(m.log_time_ns));
        }
        // The watermark passing the last state by more than gap_s ends the last episode.
        let last = batch
            .trajectories
            .last()
            .unwrap()
            .log_times_ns
            .last()
            .unwrap();
        streamed.extend(assembler.advance(last + 600_000_000));
        assert_eq!(assembler.open_states(), 0, "{name}");
        assert_eq!(streamed, batch.trajectories, "{name}");
        assert_eq!(
            assembler.dimension_names().unwrap(),
            batch.dimension_names,
            "{name}"
        );
        if name == "states.toml" {
            assert_eq!(batch.summary.states_per_episode, [7, 7, 6, 7, 7, 6]);
        }
    }
}
