//! Writer -> reader round trips of dynamic values, schemas, and CDR in both byte orders.

mod common;

use bags::{
    builtin_type, decode, encode, parse_definition, Array, Bag, BagWriter, Compression, Message,
    MessageFilter, Qos, TypeSource, Value, WriterOptions,
};
use common::{write_robot_bag, T0};
use serde_json::json;

#[test]
fn robot_bag_reads_back_every_value_in_log_time_order() {
    for compression in [Compression::Zstd, Compression::Lz4, Compression::None] {
        let tmp = tempfile::tempdir().unwrap();
        let path = write_robot_bag(&tmp.path().join("robot"), 50, compression);
        let bag = Bag::open(&path).unwrap();
        assert_eq!(bag.message_count(), 200);
        assert_eq!(bag.metadata().unwrap().version, 9);
        let times: Vec<u64> = bag
            .messages(&MessageFilter::default())
            .map(|m| m.log_time_ns)
            .collect();
        assert!(times.windows(2).all(|w| w[0] <= w[1]));
        let js = bag
            .topics()
            .iter()
            .position(|t| t.name == "/joint_states")
            .unwrap();
        let resolved = bag.message_type(js).unwrap();
        assert_eq!(
            resolved.source,
            TypeSource::Definition,
            "the written schema carries every dependency"
        );
        let first = bag
            .messages(&MessageFilter::topics(["/joint_states"]))
            .next()
            .unwrap();
        assert_eq!(first.log_time_ns, T0);
        let msg = decode(&resolved.ty, first.data).unwrap();
        assert_eq!(
            msg.get("position"),
            Some(&Value::Array(Array::F64(vec![
                0.0,
                0.1,
                0.2,
                0.30000000000000004,
                0.4,
                0.5,
                0.6000000000000001
            ])))
        );
        assert_eq!(bag.topics()[js].qos, vec![Qos::reliable(10)]);
    }
}

#[test]
fn time_window_and_topic_filters() {
    let tmp = tempfile::tempdir().unwrap();
    let bag = Bag::open(write_robot_bag(
        &tmp.path().join("b"),
        10,
        Compression::Zstd,
    ))
    .unwrap();
    let filter = MessageFilter {
        topics: vec!["/odom".into()],
        start_ns: Some(T0 + 5_000_000),
        end_ns: Some(T0 + 45_000_000),
    };
    let times: Vec<u64> = bag.messages(&filter).map(|m| m.log_time_ns).collect();
    let expected: Vec<u64> = (0..4).map(|k| T0 + 12_000_000 + k * 10_000_000).collect();
    assert_eq!(times, expected);
}

const CUSTOM: &str = "\
uint8 MODE_RUN=1
string GREETING=\"hi # not a comment\"
std_msgs/Header header
float64[3] fixed
int32[<=4] bounded
string<=8 short \"abc\"
wstring wide
Limit[] limits
bool flag true
================================================================================
MSG: robot_msgs/Limit
float32 lower -1.5
int64 big
";

#[test]
fn custom_type_encodes_and_decodes_in_both_byte_orders() {
    let ty = parse_definition("robot_msgs/msg/Custom", CUSTOM).unwrap();
    assert_eq!(ty.constants[1].value, "hi # not a comment");
    let mut msg = Message::default_for(&ty);
    assert_eq!(msg.get("short"), Some(&Value::String("abc".into())));
    assert_eq!(msg.get("flag"), Some(&Value::Bool(true)));
    msg.set("wide", Value::String("wïde ✓".into())).unwrap();
    let limit_ty = match &ty.fields[5].base {
        bags::schema::BaseType::Message(m) => m.clone(),
        _ => unreachable!(),
    };
    let mut limit = Message::default_for(&limit_ty);
    assert_eq!(limit.get("lower"), Some(&Value::F32(-1.5)));
    limit.set("big", Value::I64(i64::MIN)).unwrap();
    msg.set(
        "limits",
        Value::Array(Array::Message(vec![limit.clone(), limit])),
    )
    .unwrap();
    msg.set("bounded", Value::Array(Array::I32(vec![1, -2, 3])))
        .unwrap();
    for big_endian in [false, true] {
        let bytes = encode(&msg, big_endian).unwrap();
        assert_eq!(bytes[1], u8::from(!big_endian));
        assert_eq!(decode(&ty, &bytes).unwrap(), msg);
    }
    msg.set("bounded", Value::Array(Array::I32(vec![0; 5])))
        .unwrap();
    let err = encode(&msg, false).unwrap_err().to_string();
    assert!(err.contains("bounded") && err.contains("bound 4"), "{err}");
}

#[test]
fn array_defaults_from_the_definition() {
    let ty = parse_definition(
        "t/msg/D",
        "int32[3] a [1, -2, 3]\nfloat64[] b [0.5]\nstring[] c [\"x\", \"y\"]\nint8[2] z",
    )
    .unwrap();
    assert_eq!(
        Message::default_for(&ty).to_json(),
        r#"{"a": [1, -2, 3], "b": [0.5], "c": ["x", "y"], "z": [0, 0]}"#
    );
}

#[test]
fn big_endian_bytes_decode_with_body_relative_alignment() {
    let ty = parse_definition("t/msg/A", "uint8 a\nfloat64 b\nstring c\nuint16[] d").unwrap();
    // body: a@0, pad to 8, b@8..16, c len@16 "xy\0"@20..23, d count aligned to 24, elements@28.
    let mut be = vec![0, 0, 0, 0, 7, 0, 0, 0, 0, 0, 0, 0];
    be.extend(2.5f64.to_be_bytes());
    be.extend(3u32.to_be_bytes());
    be.extend(b"xy\0");
    be.push(0);
    be.extend(2u32.to_be_bytes());
    be.extend(258u16.to_be_bytes());
    be.extend(1u16.to_be_bytes());
    let msg = decode(&ty, &be).unwrap();
    assert_eq!(
        msg.to_json(),
        r#"{"a": 7, "b": 2.5, "c": "xy", "d": [258, 1]}"#
    );
}

#[test]
fn service_definitions_split_into_request_and_response() {
    let text = "service_msgs/ServiceEventInfo info\nAddTwoInts_Request[<=1] request\nAddTwoInts_Response[<=1] response\n\
================================================================================\nMSG: example_interfaces/srv/AddTwoInts\nint64 a\nint64 b\n---\nint64 sum\n";
    let ty = parse_definition("example_interfaces/srv/AddTwoInts_Event", text).unwrap();
    let names: Vec<&str> = ty.fields.iter().map(|f| f.name.as_str()).collect();
    assert_eq!(names, ["info", "request", "response"]);
    let json = Message::default_for(&ty).to_json();
    assert!(json.contains("\"request\": []"), "{json}");
}

#[test]
fn json_rendering_of_special_floats_and_64_bit_integers() {
    let ty = parse_definition(
        "t/msg/B",
        "float64[3] f\nfloat32 g\nuint64 u\nint64 i\nchar c\nbyte[2] b",
    )
    .unwrap();
    let msg = Message::from_json(
        &ty,
        &json!({"f": ["NaN", "Infinity", "-Infinity"], "g": 0.1, "u": u64::MAX, "i": i64::MIN, "c": 65, "b": [0, 255]}),
    )
    .unwrap();
    assert_eq!(
        msg.to_json(),
        r#"{"f": ["NaN", "Infinity", "-Infinity"], "g": 0.1, "u": 18446744073709551615, "i": -9223372036854775808, "c": 65, "b": [0, 255]}"#
    );
}

#[test]
fn learner_status_topic_with_header_dependency() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../msgs/msg/LearnerStatus.msg"
    ))
    .unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let mut writer =
        BagWriter::create(tmp.path().join("status"), WriterOptions::default()).unwrap();
    let topic = writer
        .add_topic(
            "/learner/status",
            "sac_eo_msgs/msg/LearnerStatus",
            &text,
            &[Qos::reliable(10)],
        )
        .unwrap();
    let ty = writer.topic_type(topic).clone();
    let mut msg = Message::default_for(&ty);
    msg.set("phase", Value::String("training".into())).unwrap();
    msg.set("eps_k", Value::F64(0.25)).unwrap();
    writer.write(topic, 5, &msg).unwrap();
    writer.flush().unwrap();
    let dir = writer.finish().unwrap();
    let bag = Bag::open(dir).unwrap();
    let schema = bag.topics()[0].definition.clone().unwrap();
    assert!(
        schema.contains("MSG: std_msgs/Header") && schema.contains("MSG: builtin_interfaces/Time")
    );
    let m = bag.messages(&MessageFilter::default()).next().unwrap();
    assert_eq!(
        decode(&bag.message_type(0).unwrap().ty, m.data).unwrap(),
        msg
    );
    assert_eq!(
        builtin_type("sac_eo_msgs/msg/LearnerStatus")
            .unwrap()
            .fields
            .len(),
        ty.fields.len()
    );
}

#[test]
fn a_crashed_writer_leaves_a_readable_prefix() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("crash");
    let mut writer = BagWriter::create(&dir, WriterOptions::default()).unwrap();
    let ty = builtin_type("std_msgs/msg/Float64").unwrap();
    let topic = writer
        .add_topic_type("/x", &ty, &[Qos::reliable(1)])
        .unwrap();
    for i in 0..100 {
        let msg = Message::from_json(&ty, &json!({"data": i as f64})).unwrap();
        writer.write(topic, i, &msg).unwrap();
    }
    writer.flush().unwrap();
    // The process dies here: no finish, no metadata.yaml.
    std::mem::forget(writer);
    let err = Bag::open(&dir).err().unwrap().to_string();
    assert!(
        err.contains("crash_0.mcap") && err.contains("without an MCAP footer"),
        "{err}"
    );
    let bag = Bag::open_with(
        &dir,
        &bags::OpenOptions {
            keep_readable_prefix: true,
        },
    )
    .unwrap();
    assert_eq!(bag.message_count(), 100);
    assert!(bag.metadata().is_none());
}

#[test]
fn service_event_topics_round_trip() {
    let text = "service_msgs/ServiceEventInfo info\nAddTwoInts_Request[<=1] request\nAddTwoInts_Response[<=1] response\n\
================================================================================\nMSG: example_interfaces/srv/AddTwoInts\nint64 a\nint64 b\n---\nint64 sum\n";
    let tmp = tempfile::tempdir().unwrap();
    let mut writer = BagWriter::create(tmp.path().join("srv"), WriterOptions::default()).unwrap();
    let topic = writer
        .add_topic(
            "/add/_service_event",
            "example_interfaces/srv/AddTwoInts_Event",
            text,
            &[],
        )
        .unwrap();
    let ty = writer.topic_type(topic).clone();
    let msg = Message::from_json(
        &ty,
        &json!({"info": {"event_type": 1, "sequence_number": 7}, "request": [{"a": 2, "b": 3}], "response": [{"sum": 5}]}),
    )
    .unwrap();
    writer.write(topic, 1, &msg).unwrap();
    let bag = Bag::open(writer.finish().unwrap()).unwrap();
    let resolved = bag.message_type(0).unwrap();
    let m = bag.messages(&MessageFilter::default()).next().unwrap();
    let back = decode(&resolved.ty, m.data).unwrap();
    assert_eq!(back, msg);
    assert!(back
        .to_json()
        .contains(r#""request": [{"a": 2, "b": 3}], "response": [{"sum": 5}]"#));
}
