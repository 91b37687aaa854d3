//! Bad input: every case is an error naming the file, topic, field or offset, never a panic,
//! and what is readable of a damaged file is still returned where the format allows.

mod common;

use std::collections::BTreeMap;

use bags::{decode, parse_definition, Bag, BagError, Compression, MessageFilter, OpenOptions};
use common::{fixtures, write_robot_bag};

fn lenient() -> OpenOptions {
    OpenOptions {
        keep_readable_prefix: true,
    }
}

fn robot_mcap(dir: &std::path::Path, compression: Compression) -> std::path::PathBuf {
    let bag = write_robot_bag(&dir.join("robot"), 200, compression);
    let file = bag.join("robot_0.mcap");
    assert!(file.is_file());
    file
}

#[test]
fn truncated_mcap_keeps_its_readable_prefix() {
    for compression in [Compression::Zstd, Compression::None] {
        let tmp = tempfile::tempdir().unwrap();
        let file = robot_mcap(tmp.path(), compression);
        let bytes = std::fs::read(&file).unwrap();
        let cut = tmp.path().join("cut.mcap");
        std::fs::write(&cut, &bytes[..bytes.len() * 6 / 10]).unwrap();

        let err = Bag::open(&cut)
            .err()
            .expect("strict open fails")
            .to_string();
        assert!(
            err.contains("cut.mcap") && err.contains("byte offset") && err.contains("truncated"),
            "{err}"
        );

        let bag = Bag::open_with(&cut, &lenient()).unwrap();
        assert_eq!(bag.damage().len(), 1);
        let n = bag.message_count();
        assert!(n > 100 && n < 800, "{n} of 800 messages readable");
        let ty = bag.message_type(0).unwrap().ty;
        let js = bag.messages(&MessageFilter::topics(["/joint_states"]));
        for m in js {
            decode(&ty, m.data).unwrap();
        }
    }
}

#[test]
fn corrupt_chunk_is_reported_and_later_chunks_still_read() {
    let tmp = tempfile::tempdir().unwrap();
    let file = robot_mcap(tmp.path(), Compression::Zstd);
    let mut bytes = std::fs::read(&file).unwrap();
    // Damage the compressed payload of the second chunk (opcode 0x06 record).
    let chunks: Vec<usize> = {
        let mut pos = 8;
        let mut found = Vec::new();
        while pos + 9 <= bytes.len() {
            let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
            if bytes[pos] == 0x06 {
                found.push(pos);
            }
            if bytes[pos] == 0x0f {
                break;
            }
            pos += 9 + len;
        }
        found
    };
    assert!(chunks.len() > 3, "{} chunks", chunks.len());
    let target = chunks[1] + 9 + 60;
    for b in &mut bytes[target..target + 16] {
        *b ^= 0x5a;
    }
    std::fs::write(&file, &bytes).unwrap();
    let err = Bag::open(file.parent().unwrap())
        .err()
        .expect("strict open fails")
        .to_string();
    assert!(
        err.contains("corrupt chunk") && err.contains(&format!("byte offset {}", chunks[1])),
        "{err}"
    );
    let bag = Bag::open_with(file.parent().unwrap(), &lenient()).unwrap();
    assert_eq!(bag.damage().len(), 1);
    assert!(bag.message_count() < 800 && bag.message_count() > 600);
    let last = bag.messages(&MessageFilter::default()).last().unwrap();
    assert!(
        last.log_time_ns > common::T0 + 3_000_000_000,
        "chunks after the damage were read"
    );
}

#[test]
fn metadata_pointing_at_missing_files() {
    let tmp = tempfile::tempdir().unwrap();
    let source = fixtures().join("split_wbag");
    std::fs::copy(
        source.join("metadata.yaml"),
        tmp.path().join("metadata.yaml"),
    )
    .unwrap();
    std::fs::copy(source.join("wbag_0.mcap"), tmp.path().join("wbag_0.mcap")).unwrap();
    let err = Bag::open(tmp.path()).err().unwrap();
    assert!(matches!(err, BagError::MissingFile { .. }));
    let line = err.to_string();
    assert!(
        line.contains("metadata.yaml") && line.contains("wbag_1.mcap"),
        "{line}"
    );
}

#[test]
fn unparsable_metadata_and_non_bags() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(
        tmp.path().join("metadata.yaml"),
        "rosbag2_bagfile_information: [1, 2",
    )
    .unwrap();
    let line = Bag::open(tmp.path()).err().unwrap().to_string();
    assert!(
        line.contains("metadata.yaml") && line.contains("not valid YAML"),
        "{line}"
    );
    let empty = tmp.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    assert!(Bag::open(&empty)
        .err()
        .unwrap()
        .to_string()
        .contains("not a rosbag2 bag"));
    let fake = tmp.path().join("fake.mcap");
    std::fs::write(&fake, b"hello world").unwrap();
    assert!(Bag::open(&fake)
        .err()
        .unwrap()
        .to_string()
        .contains("bad magic"));
    assert!(Bag::open(tmp.path().join("nope"))
        .err()
        .unwrap()
        .to_string()
        .contains("nope"));
}

#[test]
fn schemas_that_do_not_parse_name_type_and_line() {
    let cases = [
        ("int32 a\nfloat64[ b\n", "line 2", "unclosed `[`"),
        ("int32\n", "line 1", "missing or invalid field name"),
        (
            "int32 a\n====\nint32 b\n",
            "line 3",
            "must start with `MSG: pkg/Name`",
        ),
        ("strin^g a\n", "line 1", "invalid type"),
        ("int32[] K=3\n", "line 1", "constants cannot be arrays"),
        ("string s \"open\n", "line 1", "unterminated string"),
        ("Missing m\n", "", "unknown type `t/msg/Missing`"),
    ];
    for (text, line, reason) in cases {
        let err = parse_definition("t/msg/T", text).unwrap_err().to_string();
        assert!(
            err.contains("t/msg/T") && err.contains(line) && err.contains(reason),
            "{text:?}: {err}"
        );
    }
}

#[test]
fn message_shorter_than_its_schema() {
    let ty = bags::builtin_type("sensor_msgs/msg/JointState").unwrap();
    let msg = bags::Message::from_json(
        &ty,
        &serde_json::json!({"name": ["a"], "position": [1.0, 2.0]}),
    )
    .unwrap();
    let bytes = bags::encode(&msg, false).unwrap();
    let err = decode(&ty, &bytes[..bytes.len() - 30]).unwrap_err();
    assert_eq!(err.path, vec!["position".to_string()]);
    let line = err.to_string();
    assert!(
        line.contains("sensor_msgs/msg/JointState field `position` at byte offset")
            && line.contains("too short"),
        "{line}"
    );
    assert!(decode(&ty, &[0, 1])
        .unwrap_err()
        .to_string()
        .contains("encapsulation header"));
    assert!(decode(&ty, &[0, 7, 0, 0])
        .unwrap_err()
        .to_string()
        .contains("unsupported CDR encapsulation"));
}

/// A Humble-era sqlite3 bag without a message_definitions table.
fn sqlite_bag(dir: &std::path::Path, type_name: &str, data: &[u8]) -> std::path::PathBuf {
    let path = dir.join("old.db3");
    let db = rusqlite::Connection::open(&path).unwrap();
    db.execute_batch(
        "CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL, \
         serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL);
         CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL, timestamp INTEGER NOT NULL, data BLOB NOT NULL);",
    )
    .unwrap();
    db.execute(
        "INSERT INTO topics VALUES (1, '/thing', ?1, 'cdr', '')",
        [type_name],
    )
    .unwrap();
    db.execute("INSERT INTO messages VALUES (1, 1, 42, ?1)", [data])
        .unwrap();
    path
}

#[test]
fn unknown_type_without_definition() {
    let tmp = tempfile::tempdir().unwrap();
    let bag = Bag::open(sqlite_bag(
        tmp.path(),
        "acme_msgs/msg/Widget",
        &[0, 1, 0, 0, 1],
    ))
    .unwrap();
    assert_eq!(bag.message_count(), 1);
    let line = bag.message_type(0).unwrap_err().to_string();
    assert!(
        line.contains("topic /thing")
            && line.contains("acme_msgs/msg/Widget is not in the --msg-path folders")
            && line.contains("built-in store")
            && line.contains("--msg-path DIR"),
        "{line}"
    );
    // A known type in the same situation decodes through the built-in store.
    let other = tmp.path().join("known");
    std::fs::create_dir(&other).unwrap();
    let known = Bag::open(sqlite_bag(
        &other,
        "std_msgs/msg/Int32",
        &[0, 1, 0, 0, 7, 0, 0, 0],
    ))
    .unwrap();
    let resolved = known.message_type(0).unwrap();
    assert_eq!(resolved.source, bags::TypeSource::BuiltIn);
    let m = known.messages(&MessageFilter::default()).next().unwrap();
    assert_eq!(
        decode(&resolved.ty, m.data).unwrap().to_json(),
        r#"{"data": 7}"#
    );
}

#[test]
fn mcap_schema_that_does_not_parse_names_the_topic() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("bad_schema.mcap");
    let mut writer = mcap::WriteOptions::new()
        .profile("ros2")
        .create(std::io::BufWriter::new(
            std::fs::File::create(&path).unwrap(),
        ))
        .unwrap();
    let schema = writer
        .add_schema(
            "acme_msgs/msg/Widget",
            "ros2msg",
            b"int32 a\nfloat64[x] b\n",
        )
        .unwrap();
    let channel = writer
        .add_channel(schema, "/widget", "cdr", &BTreeMap::new())
        .unwrap();
    let header = mcap::records::MessageHeader {
        channel_id: channel,
        sequence: 0,
        log_time: 1,
        publish_time: 1,
    };
    writer
        .write_to_known_channel(&header, &[0, 1, 0, 0, 1, 0, 0, 0])
        .unwrap();
    writer.finish().unwrap();
    drop(writer);
    let bag = Bag::open(&path).unwrap();
    let line = bag.message_type(0).unwrap_err().to_string();
    assert!(
        line.contains("topic /widget")
            && line.contains("line 2")
            && line.contains("invalid array size"),
        "{line}"
    );
}
