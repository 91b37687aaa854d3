//! Fails when a Rust struct drifts from its `.msg` file: field names, order and types.
//!
//! The Rust side is read with serde-reflection (what serde will actually put on the wire), the
//! ROS side by parsing the `.msg` files in `msg/`, so neither side is hand-copied into the test.

use std::collections::BTreeMap;
use std::path::Path;

use sac_eo_msgs::{
    builtin_interfaces::TIME_DEFINITION, std_msgs::HEADER_DEFINITION, Action, EnvSpec,
    EpisodeReturn, ExpertState, LearnerStatus, Observation, RosMessage, Transition,
};
use serde_reflection::{ContainerFormat, Format, Registry, Tracer, TracerConfig};

#[derive(Debug, PartialEq)]
struct MsgField {
    ros_type: String,
    name: String,
}

/// The field lines of a `.msg` text: comments and blank lines dropped, default values ignored.
fn parse_msg(text: &str, origin: &str) -> Vec<MsgField> {
    text.lines()
        .enumerate()
        .filter_map(|(index, line)| {
            let line = line.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                return None;
            }
            let mut words = line.split_whitespace();
            let (Some(ros_type), Some(name)) = (words.next(), words.next()) else {
                panic!("{origin}:{}: not a `type name` line: {line:?}", index + 1);
            };
            assert!(
                !name.contains('='),
                "{origin}:{}: constants are not mirrored in Rust: {line:?}",
                index + 1
            );
            Some(MsgField {
                ros_type: ros_type.to_owned(),
                name: name.to_owned(),
            })
        })
        .collect()
}

/// The serde format a ROS field type must have; nested types are named by their short name,
/// which is how serde-reflection names containers.
fn expected_format(ros_type: &str) -> Result<Format, String> {
    if let Some(element) = ros_type.strip_suffix("[]") {
        return Ok(Format::Seq(Box::new(expected_format(element)?)));
    }
    if ros_type.contains('[') {
        return Err(format!(
            "bounded or fixed arrays are not mirrored: {ros_type}"
        ));
    }
    Ok(match ros_type {
        "bool" => Format::Bool,
        "int8" => Format::I8,
        "uint8" | "byte" | "char" => Format::U8,
        "int16" => Format::I16,
        "uint16" => Format::U16,
        "int32" => Format::I32,
        "uint32" => Format::U32,
        "int64" => Format::I64,
        "uint64" => Format::U64,
        "float32" => Format::F32,
        "float64" => Format::F64,
        "string" => Format::Str,
        nested => {
            let short = nested.rsplit('/').next().unwrap_or(nested);
            Format::TypeName(short.to_owned())
        }
    })
}

fn check_struct(registry: &Registry, rust_name: &str, msg_text: &str, origin: &str) {
    let Some(ContainerFormat::Struct(rust_fields)) = registry.get(rust_name) else {
        panic!(
            "{rust_name} is not a traced struct: {:?}",
            registry.get(rust_name)
        );
    };
    let msg_fields = parse_msg(msg_text, origin);
    let rust: Vec<(String, Format)> = rust_fields
        .iter()
        .map(|field| (field.name.clone(), field.value.clone()))
        .collect();
    let ros: Vec<(String, Format)> = msg_fields
        .iter()
        .map(|field| {
            let format = expected_format(&field.ros_type)
                .unwrap_or_else(|error| panic!("{origin}: field {}: {error}", field.name));
            (field.name.clone(), format)
        })
        .collect();
    assert_eq!(
        rust, ros,
        "Rust struct {rust_name} differs from {origin} (left: Rust, right: .msg)"
    );
}

fn trace<M: RosMessage>(tracer: &mut Tracer) {
    tracer
        .trace_simple_type::<M>()
        .unwrap_or_else(|error| panic!("cannot trace {}: {error}", M::NAME));
}

#[test]
fn every_struct_matches_its_msg_file() {
    let mut tracer = Tracer::new(TracerConfig::default());
    trace::<Action>(&mut tracer);
    trace::<EnvSpec>(&mut tracer);
    trace::<EpisodeReturn>(&mut tracer);
    trace::<ExpertState>(&mut tracer);
    trace::<LearnerStatus>(&mut tracer);
    trace::<Observation>(&mut tracer);
    trace::<Transition>(&mut tracer);
    let registry = tracer.registry().expect("complete registry");

    let msg_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("msg");
    let mut msg_files: BTreeMap<String, String> = std::fs::read_dir(&msg_dir)
        .expect("msg/ directory")
        .map(|entry| entry.expect("msg/ entry").path())
        .filter(|path| path.extension().is_some_and(|ext| ext == "msg"))
        .map(|path| {
            let name = path.file_stem().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read_to_string(&path).expect("readable .msg"))
        })
        .collect();

    for (name, text) in &msg_files {
        check_struct(&registry, name, text, &format!("msg/{name}.msg"));
    }
    check_struct(&registry, "Header", HEADER_DEFINITION, "std_msgs/Header");
    check_struct(
        &registry,
        "Time",
        TIME_DEFINITION,
        "builtin_interfaces/Time",
    );

    // Every traced container is either a .msg of this package or one of the two dependencies.
    msg_files.insert("Header".into(), String::new());
    msg_files.insert("Time".into(), String::new());
    for rust_name in registry.keys() {
        assert!(
            msg_files.contains_key(rust_name),
            "Rust type {rust_name} has no msg/{rust_name}.msg"
        );
    }
    assert_eq!(registry.len(), 9, "seven messages plus Header and Time");
}

#[test]
fn embedded_definitions_are_the_msg_files() {
    let msg_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("msg");
    let read = |name: &str| std::fs::read_to_string(msg_dir.join(format!("{name}.msg"))).unwrap();
    assert_eq!(Transition::DEFINITION, read("Transition"));
    assert_eq!(LearnerStatus::DEFINITION, read("LearnerStatus"));
    assert_eq!(
        Transition::dds_type_name(),
        "sac_eo_msgs::msg::dds_::Transition_"
    );
    assert_eq!(Transition::ros_type_name(), "sac_eo_msgs/msg/Transition");
    assert_eq!(
        sac_eo_msgs::all_definitions().len(),
        msg_files_count(&msg_dir)
    );
}

fn msg_files_count(dir: &Path) -> usize {
    std::fs::read_dir(dir)
        .unwrap()
        .filter(|entry| {
            entry
                .as_ref()
                .unwrap()
                .path()
                .extension()
                .is_some_and(|ext| ext == "msg")
        })
        .count()
}

#[test]
fn full_definition_has_the_rosbag2_dependency_layout() {
    let full = ExpertState::full_definition();
    let sections: Vec<&str> = full
        .split("================================================================================\n")
        .collect();
    assert_eq!(sections.len(), 3, "{full}");
    assert_eq!(sections[0], ExpertState::DEFINITION);
    assert_eq!(
        sections[1],
        format!("MSG: std_msgs/Header\n{HEADER_DEFINITION}")
    );
    assert_eq!(
        sections[2],
        format!("MSG: builtin_interfaces/Time\n{TIME_DEFINITION}")
    );
}
