//! Mappings for real robot recordings: array elements selected by a field's value (`/tf`
//! transforms by child frame, joints by name whatever their order), open slices sized by the
//! first message, and orientation features of quaternions (yaw, roll, pitch and sin/cos forms).

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use bags::{builtin_type, BagWriter, Compression, Message, Qos, WriterOptions};
use serde_json::json;

const T0: u64 = 1_700_000_000_000_000_000;
const STEP: u64 = 20_000_000;
const JOINTS: [&str; 4] = ["elbow", "shoulder_lift_joint", "wrist", "shoulder_pan"];

/// Quaternion (x, y, z, w) of roll, pitch, yaw (ZYX, as tf2 and nalgebra define them).
fn quaternion(roll: f64, pitch: f64, yaw: f64) -> [f64; 4] {
    let (sr, cr) = (roll / 2.0).sin_cos();
    let (sp, cp) = (pitch / 2.0).sin_cos();
    let (sy, cy) = (yaw / 2.0).sin_cos();
    [
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    ]
}

fn yaw_at(i: u64) -> f64 {
    // Crosses +-pi: the radians wrap, sin/cos do not.
    -PI + 0.3 * i as f64
}

/// /tf with odom->base_link and base_link->arm in changing order (and some messages without
/// base_link), /odom, /joint_states with the joints in a different order in each message.
fn robot_bag(dir: &Path, steps: u64) -> PathBuf {
    let options = WriterOptions {
        compression: Compression::None,
        ..WriterOptions::default()
    };
    let mut writer = BagWriter::create(dir, options).unwrap();
    let tf_type = builtin_type("tf2_msgs/msg/TFMessage").unwrap();
    let odom_type = builtin_type("nav_msgs/msg/Odometry").unwrap();
    let js_type = builtin_type("sensor_msgs/msg/JointState").unwrap();
    let tf = writer
        .add_topic_type("/tf", &tf_type, &[Qos::reliable(100)])
        .unwrap();
    let odom = writer
        .add_topic_type("/odom", &odom_type, &[Qos::reliable(10)])
        .unwrap();
    let js = writer
        .add_topic_type("/joint_states", &js_type, &[Qos::reliable(10)])
        .unwrap();
    for i in 0..steps {
        let t = T0 + i * STEP;
        let [x, y, z, w] = quaternion(0.1, -0.2, yaw_at(i));
        let base = json!({"header": {"frame_id": "odom"}, "child_frame_id": "base_link",
            "transform": {"translation": {"x": i as f64, "y": -(i as f64) / 2.0, "z": 0.0},
                          "rotation": {"x": x, "y": y, "z": z, "w": w}}});
        let arm = json!({"header": {"frame_id": "base_link"}, "child_frame_id": "arm",
            "transform": {"translation": {"x": 9.0}, "rotation": {"w": 1.0}}});
        let transforms = if i % 2 == 0 {
            vec![arm.clone(), base]
        } else {
            vec![base, arm.clone()]
        };
        let msg = Message::from_json(&tf_type, &json!({ "transforms": transforms })).unwrap();
        writer.write(tf, t, &msg).unwrap();
        // A /tf message about other frames only: no sample of base_link.
        let other = Message::from_json(&tf_type, &json!({ "transforms": [arm] })).unwrap();
        writer.write(tf, t + 5_000_000, &other).unwrap();

        let od = Message::from_json(
            &odom_type,
            &json!({"pose": {"pose": {"orientation": {"x": x, "y": y, "z": z, "w": w}}},
                    "twist": {"twist": {"linear": {"x": 0.5 * i as f64}, "angular": {"z": -0.1}}}}),
        )
        .unwrap();
        writer.write(odom, t + 1_000_000, &od).unwrap();

        let mut names: Vec<&str> = JOINTS.to_vec();
        names.rotate_left(i as usize % 4);
        let position: Vec<f64> = names
            .iter()
            .map(|n| JOINTS.iter().position(|j| j == n).unwrap() as f64 * 10.0 + i as f64)
            .collect();
        let msg = Message::from_json(
            &js_type,
            &json!({"name": names, "position": position, "velocity": [1.0, 2.0, 3.0, 4.0], "effort": []}),
        )
        .unwrap();
        writer.write(js, t + 2_000_000, &msg).unwrap();
    }
    writer.finish().unwrap()
}

fn mapping(dir: &Path, text: &str) -> PathBuf {
    let path = dir.join("map.toml");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn tf_odometry_and_joints_by_name() {
    let tmp = tempfile::tempdir().unwrap();
    let bag = robot_bag(&tmp.path().join("robot"), 20);
    let map = mapping(
        tmp.path(),
        r#"
[alignment]
reference = "/odom"
tolerance_s = 0.01

[[state]]
topic = "/tf"
fields = ["transforms[child_frame_id=base_link].transform.translation.x",
          "transforms[child_frame_id='base_link'].transform.translation.y",
          "yaw(transforms[child_frame_id=base_link].transform.rotation)"]

[[state]]
topic = "/odom"
fields = ["twist.twist.linear.x", "twist.twist.angular.z", "roll(pose.pose.orientation)",
          "pitch(pose.pose.orientation)", "cos_yaw(pose.pose.orientation)",
          "sin_yaw(pose.pose.orientation)"]

[[state]]
topic = "/joint_states"
fields = ["position[name=shoulder_lift_joint]", "velocity[2:]"]
"#,
    );
    let states = bags::load_expert_states(&bag, &map).unwrap();
    assert_eq!(states.summary.unaligned_steps, 0);
    assert_eq!(states.trajectories.len(), 1);
    let trajectory = &states.trajectories[0];
    assert_eq!(trajectory.states.len(), 20);
    assert_eq!(states.dimension_names.len(), 3 + 6 + 1 + 2);
    assert_eq!(
        states.dimension_names[2],
        "/tf:yaw(transforms[child_frame_id=base_link].transform.rotation)"
    );
    assert_eq!(states.dimension_names[10], "/joint_states:velocity[2]");
    for (i, s) in trajectory.states.iter().enumerate() {
        let i = i as u64;
        let yaw = yaw_at(i);
        let wrapped = (yaw + PI).rem_euclid(2.0 * PI) - PI;
        assert_eq!(s[0], i as f64);
        assert_eq!(s[1], -(i as f64) / 2.0);
        let d = (s[2] - wrapped).abs();
        assert!(
            d < 1e-9 || (d - 2.0 * PI).abs() < 1e-9,
            "{i}: {} vs {wrapped}",
            s[2]
        );
        assert_eq!(s[3], 0.5 * i as f64);
        assert_eq!(s[4], -0.1);
        assert!(
            (s[5] - 0.1).abs() < 1e-9 && (s[6] + 0.2).abs() < 1e-9,
            "{s:?}"
        );
        assert!((s[7] - yaw.cos()).abs() < 1e-9 && (s[8] - yaw.sin()).abs() < 1e-9);
        // shoulder_lift_joint is joint 1 whatever its place in the message.
        assert_eq!(s[9], 10.0 + i as f64);
        assert_eq!(&s[10..], &[3.0, 4.0]);
    }
}

#[test]
fn selection_errors_name_the_field() {
    let tmp = tempfile::tempdir().unwrap();
    let bag = robot_bag(&tmp.path().join("robot"), 3);
    for (field, expected) in [
        (
            "transforms[child_frame_id=nowhere].transform.translation.x",
            "no message of the topic has the selected element",
        ),
        (
            "transforms[frame=x].transform.translation.x",
            "field `frame` does not exist",
        ),
        (
            "yaw(transforms[0].transform.translation.x)",
            "not a quaternion",
        ),
        (
            "yaw(transforms[0].transform.translation)",
            "not a quaternion",
        ),
        (
            "heading(transforms[0].transform.rotation)",
            "unknown function `heading`",
        ),
        ("transforms[0].transform.rotation", "or an angle: yaw("),
    ] {
        let map = mapping(
            tmp.path(),
            &format!("[[state]]\ntopic = \"/tf\"\nfields = [\"{field}\"]\n"),
        );
        let err = bags::load_expert_states(&bag, &map)
            .unwrap_err()
            .to_string();
        assert!(err.contains(expected), "{field}: {err}");
    }
    let map = mapping(
        tmp.path(),
        "[[state]]\ntopic = \"/joint_states\"\nfields = [\"position[name=nobody]\"]\n",
    );
    let err = bags::load_expert_states(&bag, &map)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("no message of the topic has the selected element"),
        "{err}"
    );
}
