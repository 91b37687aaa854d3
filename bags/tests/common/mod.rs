//! Bags written with the crate's own writer from dynamic values, for the integration tests.

#![allow(dead_code)] // each test binary uses its own subset of these helpers

use std::path::{Path, PathBuf};

use bags::{builtin_type, BagWriter, Compression, Message, Qos, WriterOptions};
use serde_json::json;

pub const T0: u64 = 1_700_000_000_000_000_000;
pub const STEP: u64 = 10_000_000;

pub fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("testdata/rosbag2")
}

/// A robot bag: /joint_states (JointState, 100 Hz) and /odom (Odometry, offset by 2 ms),
/// two episodes of `per_episode` steps separated by a 1 s pause.
pub fn write_robot_bag(dir: &Path, per_episode: usize, compression: Compression) -> PathBuf {
    let options = WriterOptions {
        compression,
        chunk_size: 4096,
        ..WriterOptions::default()
    };
    let mut writer = BagWriter::create(dir, options).unwrap();
    let joint_type = builtin_type("sensor_msgs/msg/JointState").unwrap();
    let odom_type = builtin_type("nav_msgs/msg/Odometry").unwrap();
    let joints = writer
        .add_topic_type("/joint_states", &joint_type, &[Qos::reliable(10)])
        .unwrap();
    let odom = writer
        .add_topic_type("/odom", &odom_type, &[Qos::reliable(10)])
        .unwrap();
    for episode in 0..2u64 {
        for step in 0..per_episode as u64 {
            let t =
                T0 + episode * 1_000_000_000 + episode * per_episode as u64 * STEP + step * STEP;
            let x = step as f64;
            let js = Message::from_json(
                &joint_type,
                &json!({
                    "header": {"stamp": {"sec": t / 1_000_000_000, "nanosec": t % 1_000_000_000}, "frame_id": "base"},
                    "name": ["a", "b", "c", "d", "e", "f", "g"],
                    "position": (0..7).map(|k| x + k as f64 * 0.1).collect::<Vec<_>>(),
                    "velocity": (0..7).map(|k| -(k as f64)).collect::<Vec<_>>(),
                    "effort": []
                }),
            )
            .unwrap();
            writer.write(joints, t, &js).unwrap();
            let od = Message::from_json(
                &odom_type,
                &json!({
                    "header": {"frame_id": "odom"},
                    "child_frame_id": "base_link",
                    "pose": {"pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.5 + x}}},
                    "twist": {"twist": {"linear": {"x": 2.0 * x}}}
                }),
            )
            .unwrap();
            writer.write(odom, t + 2_000_000, &od).unwrap();
        }
    }
    writer.finish().unwrap()
}
