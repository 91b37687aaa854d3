//! Definitions found as ROS finds them (bag, --msg-path, AMENT_PREFIX_PATH, built-in store),
//! service event types derived from .srv definitions, and `byte` as 0..255.

use std::path::Path;
use std::sync::Arc;

use bags::{
    builtin_type, decode, encode, parse_definition, Bag, BagWriter, Compression, Message,
    MessageFilter, Qos, SearchPath, TypeRegistry, TypeSource, WriterOptions,
};
use serde_json::json;

const ADD_TWO_INTS: &str = "# a comment\nint64 a\nint64 b\n---\nint64 sum\n";

fn share_tree(root: &Path) {
    let msg = root.join("acme_msgs/msg");
    let srv = root.join("acme_msgs/srv");
    std::fs::create_dir_all(&msg).unwrap();
    std::fs::create_dir_all(&srv).unwrap();
    std::fs::write(
        msg.join("Widget.msg"),
        "std_msgs/Header header\nPart[] parts\nbyte flags\n",
    )
    .unwrap();
    std::fs::write(msg.join("Part.msg"), "string name\nfloat64 mass 1.5\n").unwrap();
    std::fs::write(srv.join("AddTwoInts.srv"), ADD_TWO_INTS).unwrap();
    std::fs::write(msg.join("Broken.msg"), "int32[ broken\n").unwrap();
}

#[test]
fn service_event_type_follows_from_the_srv() {
    let ty = parse_definition("acme_msgs/srv/AddTwoInts", ADD_TWO_INTS);
    assert!(ty.is_err(), "the .srv itself is not a message type");
    let mut registry = TypeRegistry::new();
    registry
        .add_definition("acme_msgs/srv/AddTwoInts", ADD_TWO_INTS)
        .unwrap();
    let event = registry.resolve("acme_msgs/srv/AddTwoInts_Event").unwrap();
    let names: Vec<&str> = event.fields.iter().map(|f| f.name.as_str()).collect();
    assert_eq!(names, ["info", "request", "response"]);
    assert_eq!(
        event.fields[1].type_text(),
        "acme_msgs/srv/AddTwoInts_Request[<=1]"
    );
    let msg = Message::from_json(
        &event,
        &json!({
            "info": {"event_type": 1, "stamp": {"sec": 3, "nanosec": 4}, "client_gid": vec![7; 16],
                     "sequence_number": 9},
            "request": [{"a": 2, "b": 40}],
            "response": []
        }),
    )
    .unwrap();
    let bytes = encode(&msg, false).unwrap();
    assert_eq!(decode(&event, &bytes).unwrap().to_json(), msg.to_json());
    // The text written into a bag parses back to the same layout, and so does the .srv text
    // stored under the event's own name.
    let again =
        parse_definition("acme_msgs/srv/AddTwoInts_Event", &event.definition_text()).unwrap();
    assert_eq!(decode(&again, &bytes).unwrap().to_json(), msg.to_json());
    let from_srv = parse_definition("acme_msgs/srv/AddTwoInts_Event", ADD_TWO_INTS).unwrap();
    assert_eq!(decode(&from_srv, &bytes).unwrap().to_json(), msg.to_json());
}

#[test]
fn builtin_store_has_services_and_their_events() {
    for name in [
        "std_srvs/srv/SetBool_Event",
        "lifecycle_msgs/srv/ChangeState_Event",
        "rcl_interfaces/srv/GetParameters_Request",
        "type_description_interfaces/srv/GetTypeDescription_Response",
        "tf2_msgs/msg/TFMessage",
        "trajectory_msgs/msg/JointTrajectory",
        "lifecycle_msgs/msg/TransitionEvent",
        "control_msgs/msg/JointTrajectoryControllerState",
        "control_msgs/action/FollowJointTrajectory_Goal",
        "control_msgs/srv/QueryTrajectoryState_Event",
        "example_interfaces/srv/AddTwoInts_Event",
        "tf2_msgs/msg/TF2Error",
        "stereo_msgs/msg/DisparityImage",
        "actionlib_msgs/msg/GoalStatusArray",
    ] {
        builtin_type(name).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
    // Defaults come from the .msg files themselves.
    let ty = builtin_type("rcl_interfaces/msg/ParameterDescriptor").unwrap();
    assert!(ty.fields.iter().any(|f| f.default.is_some()), "{ty:?}");
}

#[test]
fn every_type_in_the_builtin_store_resolves() {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("src/builtin_types.msg"),
    )
    .unwrap();
    let mut count = 0;
    for name in text.lines().filter_map(|l| l.strip_prefix("MSG: ")) {
        let parts: &[&str] = if name.contains("/srv/") {
            &["_Request", "_Response", "_Event"]
        } else if name.contains("/action/") {
            &["_Goal", "_Result", "_Feedback"]
        } else {
            &[""]
        };
        for suffix in parts {
            builtin_type(&format!("{name}{suffix}"))
                .unwrap_or_else(|e| panic!("{name}{suffix}: {e}"));
            count += 1;
        }
    }
    assert!(count > 300, "{count} types");
    // control_msgs' JTC state as its Jazzy .msg has it, with its dependencies.
    let ty = builtin_type("control_msgs/msg/JointTrajectoryControllerState").unwrap();
    let fields: Vec<String> = ty
        .fields
        .iter()
        .map(|f| format!("{} {}", f.type_text(), f.name))
        .collect();
    assert_eq!(
        fields,
        [
            "std_msgs/Header header",
            "string[] joint_names",
            "trajectory_msgs/JointTrajectoryPoint reference",
            "trajectory_msgs/JointTrajectoryPoint feedback",
            "trajectory_msgs/JointTrajectoryPoint error",
            "trajectory_msgs/JointTrajectoryPoint output",
            "string[] multi_dof_joint_names",
            "trajectory_msgs/MultiDOFJointTrajectoryPoint multi_dof_reference",
            "trajectory_msgs/MultiDOFJointTrajectoryPoint multi_dof_feedback",
            "trajectory_msgs/MultiDOFJointTrajectoryPoint multi_dof_error",
            "trajectory_msgs/MultiDOFJointTrajectoryPoint multi_dof_output",
            "float64 speed_scaling_factor",
        ]
    );
}

#[test]
fn msg_path_resolves_types_with_their_dependencies() {
    let tmp = tempfile::tempdir().unwrap();
    share_tree(tmp.path());
    let search = Arc::new(SearchPath::only(&[tmp.path().to_path_buf()]));
    let registry = TypeRegistry::with_search_path(search.clone());
    let (ty, source) = registry
        .resolve_with_source("acme_msgs/msg/Widget")
        .unwrap();
    // Where the type itself was found (its Header comes from the built-in store).
    assert_eq!(source, TypeSource::MsgPath(tmp.path().to_path_buf()));
    let (part, source) = registry.resolve_with_source("acme_msgs/Part").unwrap();
    assert_eq!(source, TypeSource::MsgPath(tmp.path().to_path_buf()));
    assert_eq!(part.fields[1].default.as_deref(), Some("1.5"));
    assert_eq!(ty.fields[1].type_text(), "acme_msgs/Part[]");
    registry
        .resolve("acme_msgs/srv/AddTwoInts_Event")
        .expect("services in a share tree give their event type");
    // A file that does not parse is skipped, not fatal.
    let err = registry.resolve("acme_msgs/msg/Broken").unwrap_err();
    assert!(err.to_string().contains("unknown type"), "{err}");
    // One package folder works as well as a share tree.
    let one = SearchPath::only(&[tmp.path().join("acme_msgs")]);
    TypeRegistry::with_search_path(Arc::new(one))
        .resolve("acme_msgs/msg/Part")
        .unwrap();
}

#[test]
fn bag_without_definitions_uses_msg_path_and_resolves_once() {
    let tmp = tempfile::tempdir().unwrap();
    share_tree(&tmp.path().join("share"));
    let search = Arc::new(SearchPath::only(&[tmp.path().join("share")]));
    let ty = TypeRegistry::with_search_path(search.clone())
        .resolve("acme_msgs/msg/Widget")
        .unwrap();
    let msg = Message::from_json(
        &ty,
        &json!({"header": {"frame_id": "base"}, "parts": [{"name": "arm", "mass": 2.0}], "flags": 255}),
    )
    .unwrap();
    let bytes = encode(&msg, false).unwrap();
    let dir = tmp.path().join("bag");
    let options = WriterOptions {
        compression: Compression::None,
        ..WriterOptions::default()
    };
    let mut writer = BagWriter::create(&dir, options).unwrap();
    let raw = writer
        .add_topic_raw(
            "/widget",
            "acme_msgs/msg/Widget",
            "",
            "",
            &[Qos::reliable(10)],
        )
        .unwrap();
    assert!(
        writer.write(raw, 1, &msg).is_err(),
        "raw topics take bytes only"
    );
    writer.write_raw(raw, 1, &bytes).unwrap();
    writer.write_raw(raw, 2, &bytes).unwrap();
    writer.finish().unwrap();

    let bag = Bag::open(&dir)
        .unwrap()
        .with_search_path(Arc::new(SearchPath::only(&[])));
    assert_eq!(bag.topics()[0].type_name, "acme_msgs/msg/Widget");
    let err = bag.message_type(0).unwrap_err().to_string();
    assert!(err.contains("--msg-path DIR"), "{err}");

    let bag = Bag::open(&dir).unwrap().with_search_path(search);
    let first = bag.message_type(0).unwrap();
    let second = bag.message_type(0).unwrap();
    assert!(
        Arc::ptr_eq(&first.ty, &second.ty),
        "resolved once per topic"
    );
    let m = bag.messages(&MessageFilter::default()).next().unwrap();
    let decoded = decode(&first.ty, m.data).unwrap();
    assert_eq!(decoded.to_json(), msg.to_json());
    assert!(decoded.to_json().contains("\"flags\": 255"));
}

#[test]
fn byte_is_unsigned_everywhere() {
    let ty = parse_definition(
        "acme_msgs/msg/Bytes",
        "byte one\nbyte[3] three [0, 1, 255]\nbyte[] many\nchar c\n",
    )
    .unwrap();
    let defaults = Message::default_for(&ty);
    assert_eq!(
        defaults.to_json(),
        r#"{"one": 0, "three": [0, 1, 255], "many": [], "c": 0}"#
    );
    let bytes = [0, 1, 0, 0, 0xff, 0, 1, 0xff, 2, 0, 0, 0, 0xfe, 0xff, 0xff];
    let decoded = decode(&ty, &bytes).unwrap();
    assert_eq!(
        decoded.to_json(),
        r#"{"one": 255, "three": [0, 1, 255], "many": [254, 255], "c": 255}"#
    );
    let back = Message::from_json(&ty, &serde_json::from_str(&decoded.to_json()).unwrap()).unwrap();
    assert_eq!(encode(&back, false).unwrap(), bytes);
    assert!(Message::from_json(&ty, &json!({"one": -1})).is_err());
    assert!(Message::from_json(&ty, &json!({"one": 256})).is_err());
}

#[test]
fn expert_states_read_types_from_msg_paths() {
    // What the learner's `expert_msg_path` does: a bag of a custom type without definitions,
    // mapped to states through the type found in a share tree.
    let tmp = tempfile::tempdir().unwrap();
    let share = tmp.path().join("share");
    share_tree(&share);
    let ty =
        TypeRegistry::with_search_path(Arc::new(SearchPath::only(std::slice::from_ref(&share))))
            .resolve("acme_msgs/msg/Widget")
            .unwrap();
    let dir = tmp.path().join("bag");
    let mut writer = BagWriter::create(&dir, WriterOptions::default()).unwrap();
    let raw = writer
        .add_topic_raw("/widget", "acme_msgs/msg/Widget", "", "", &[])
        .unwrap();
    for i in 0..3u64 {
        let msg = Message::from_json(
            &ty,
            &json!({"parts": [{"name": "arm", "mass": i as f64}], "flags": 200 + i}),
        )
        .unwrap();
        writer
            .write_raw(raw, i * 10_000_000, &encode(&msg, false).unwrap())
            .unwrap();
    }
    writer.finish().unwrap();
    let map = tmp.path().join("map.toml");
    std::fs::write(
        &map,
        "[[state]]\ntopic = \"/widget\"\nfields = [\"parts[name=arm].mass\", \"flags\"]\n",
    )
    .unwrap();

    let states = bags::load_expert_states_with(&dir, &map, std::slice::from_ref(&share)).unwrap();
    assert_eq!(
        states.trajectories[0].states,
        [[0.0, 200.0], [1.0, 201.0], [2.0, 202.0]]
    );
    let err = bags::load_expert_states_with(&dir, &map, &[tmp.path().join("nowhere")])
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("nowhere") && err.contains("not a folder"),
        "{err}"
    );
}
