//! metadata.yaml of every version (1-9, and none) opens, with its QoS and topics.

mod common;

use bags::{Bag, Metadata, Qos};

const QOS_STRING: &str = "\"- history: 1\\n  depth: 10\\n  reliability: 1\\n  durability: 2\\n  deadline:\\n    sec: 9223372036\\n    nsec: 854775807\\n  lifespan:\\n    sec: 9223372036\\n    nsec: 854775807\\n  liveliness: 1\\n  liveliness_lease_duration:\\n    sec: 9223372036\\n    nsec: 854775807\\n  avoid_ros_namespace_conventions: false\"";

const QOS_LIST: &str = "
        - history: keep_last
          depth: 10
          reliability: reliable
          durability: volatile
          deadline: {sec: 9223372036, nsec: 854775807}
          lifespan: {sec: 9223372036, nsec: 854775807}
          liveliness: automatic
          liveliness_lease_duration: {sec: 9223372036, nsec: 854775807}
          avoid_ros_namespace_conventions: false";

fn metadata_text(version: Option<u32>) -> String {
    let v = version.unwrap_or(1);
    let mut out = String::from("rosbag2_bagfile_information:\n");
    if let Some(v) = version {
        out += &format!("  version: {v}\n");
    }
    out += "  storage_identifier: mcap\n  relative_file_paths: [talker.mcap]\n";
    out += "  duration: {nanoseconds: 4531096768}\n  starting_time: {nanoseconds_since_epoch: 1585866235112411371}\n";
    out += "  message_count: 20\n  topics_with_message_count:\n";
    for (name, ty, count) in [
        ("/topic", "std_msgs/msg/String", 10),
        ("/rosout", "rcl_interfaces/msg/Log", 10),
    ] {
        out += &format!("    - message_count: {count}\n      topic_metadata:\n        name: {name}\n        type: {ty}\n        serialization_format: cdr\n");
        if v >= 9 {
            out += &format!("        offered_qos_profiles:{QOS_LIST}\n");
        } else if v >= 4 {
            out += &format!("        offered_qos_profiles: {QOS_STRING}\n");
        }
        if v >= 7 {
            out += "        type_description_hash: RIHS01_abc\n";
        }
    }
    if v >= 3 {
        out += "  compression_format: ''\n  compression_mode: ''\n";
    }
    if v >= 5 {
        out += "  files:\n    - path: talker.mcap\n      starting_time: {nanoseconds_since_epoch: 1585866235112411371}\n      duration: {nanoseconds: 4531096768}\n      message_count: 20\n";
    }
    if v >= 6 {
        out += "  custom_data: {robot: arm}\n";
    }
    if v >= 8 {
        out += "  ros_distro: jazzy\n";
    }
    out
}

#[test]
fn every_metadata_version_opens() {
    for version in [
        None,
        Some(1),
        Some(2),
        Some(3),
        Some(4),
        Some(5),
        Some(6),
        Some(7),
        Some(8),
        Some(9),
    ] {
        let tmp = tempfile::tempdir().unwrap();
        std::fs::copy(
            common::fixtures().join("talker_mcap/talker.mcap"),
            tmp.path().join("talker.mcap"),
        )
        .unwrap();
        std::fs::write(tmp.path().join("metadata.yaml"), metadata_text(version)).unwrap();
        let bag = Bag::open(tmp.path()).unwrap_or_else(|e| panic!("version {version:?}: {e}"));
        let meta = bag.metadata().unwrap();
        assert_eq!(meta.version, version.unwrap_or(0));
        assert_eq!(bag.message_count(), 20);
        let topic = bag.topic("/topic").unwrap();
        assert_eq!(topic.message_count, 10);
        if version.unwrap_or(1) >= 4 {
            assert_eq!(topic.qos, vec![Qos::reliable(10)], "version {version:?}");
        }
        if version >= Some(6) {
            assert_eq!(
                meta.custom_data.get("robot").map(String::as_str),
                Some("arm")
            );
        }
        // Writing v9 and reading it back keeps everything but the version.
        let again = Metadata::parse(&meta.to_yaml_v9()).unwrap();
        assert_eq!(
            Metadata {
                version: meta.version,
                ..again
            },
            *meta
        );
    }
}

#[test]
fn newer_metadata_versions_are_refused_by_name() {
    let err = Metadata::parse("rosbag2_bagfile_information:\n  version: 10\n").unwrap_err();
    assert!(err.contains("version 10"), "{err}");
}
