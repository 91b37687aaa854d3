//! The `bag` command on files it must not read without end, and on output it must not leave
//! half-written: a FIFO or a device where a bag or a mapping file belongs, an oversized mapping
//! file, a conversion that fails midway.

mod common;

use std::ffi::OsStr;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use bags::{builtin_type, Bag, BagWriter, Compression, Message, Qos, WriterOptions};

const BAG: &str = env!("CARGO_BIN_EXE_bag");

/// Runs `bag ARGS`; one still running after 20 s (blocked on a FIFO, say) is killed and fails
/// the test.
fn bag<S: AsRef<OsStr>>(args: &[S]) -> Output {
    let mut child = Command::new(BAG)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(20);
    while child.try_wait().unwrap().is_none() {
        if Instant::now() > deadline {
            child.kill().unwrap();
            let output = child.wait_with_output().unwrap();
            panic!(
                "bag {:?} still ran after 20 s; stderr: {}",
                args.iter().map(|a| a.as_ref()).collect::<Vec<_>>(),
                String::from_utf8_lossy(&output.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    child.wait_with_output().unwrap()
}

/// The one `bag: error:` line of a failed command.
fn error_line(output: &Output) -> String {
    assert!(!output.status.success(), "{output:?}");
    let stderr = String::from_utf8_lossy(&output.stderr);
    let lines: Vec<&str> = stderr
        .lines()
        .filter(|line| line.starts_with("bag: error: "))
        .collect();
    assert_eq!(lines.len(), 1, "{stderr}");
    lines[0].to_string()
}

fn mkfifo(path: &Path) {
    let status = Command::new("mkfifo").arg(path).status().unwrap();
    assert!(status.success(), "mkfifo {}", path.display());
}

#[test]
fn a_fifo_where_a_bag_belongs_is_refused_at_once() {
    let tmp = tempfile::tempdir().unwrap();
    let fifo = tmp.path().join("pipe.mcap");
    mkfifo(&fifo);
    for command in ["info", "echo"] {
        let line = error_line(&bag(&[OsStr::new(command), fifo.as_os_str()]));
        assert_eq!(
            line,
            format!(
                "bag: error: {}: is a FIFO (named pipe); a bag is read from a regular file only",
                fifo.display()
            )
        );
    }
    // A folder whose storage file (no metadata.yaml) or metadata.yaml is a FIFO.
    let folder = tmp.path().join("recording");
    std::fs::create_dir(&folder).unwrap();
    mkfifo(&folder.join("recording_0.mcap"));
    let line = error_line(&bag(&[OsStr::new("info"), folder.as_os_str()]));
    assert!(
        line.ends_with("recording_0.mcap: is a FIFO (named pipe); a bag's storage file is read from a regular file only"),
        "{line}"
    );
    mkfifo(&folder.join("metadata.yaml"));
    let line = error_line(&bag(&[OsStr::new("info"), folder.as_os_str()]));
    assert!(
        line.ends_with(
            "metadata.yaml: is a FIFO (named pipe); metadata.yaml is read from a regular file only"
        ),
        "{line}"
    );
}

#[test]
fn a_device_or_an_oversized_mapping_file_is_refused() {
    let bag_dir = common::fixtures().join("talker_mcap");
    let line = error_line(&bag(&[
        OsStr::new("states"),
        bag_dir.as_os_str(),
        OsStr::new("--map"),
        OsStr::new("/dev/zero"),
    ]));
    assert_eq!(
        line,
        "bag: error: /dev/zero: is a character device; a mapping file is read from a regular \
         file only"
    );
    let tmp = tempfile::tempdir().unwrap();
    let map = tmp.path().join("map.toml");
    let mut text = "[[state]]\ntopic = \"/rosout\"\nfields = [\"line\"]\n".to_string();
    while text.len() <= 1 << 20 {
        text.push_str("# padding padding padding padding padding padding padding padding\n");
    }
    std::fs::write(&map, &text).unwrap();
    let line = error_line(&bag(&[
        OsStr::new("states"),
        bag_dir.as_os_str(),
        OsStr::new("--map"),
        map.as_os_str(),
    ]));
    assert_eq!(
        line,
        format!(
            "bag: error: {}: {} bytes, more than the 1048576 bytes a mapping file may have: is \
             this the right file?",
            map.display(),
            text.len()
        )
    );
}

#[test]
fn a_conversion_that_fails_midway_leaves_no_bag() {
    let tmp = tempfile::tempdir().unwrap();
    let input = tmp.path().join("input");
    let ty = builtin_type("std_msgs/msg/String").unwrap();
    let mut writer = BagWriter::create(
        &input,
        WriterOptions {
            compression: Compression::None,
            chunk_size: 1024,
            ..WriterOptions::default()
        },
    )
    .unwrap();
    let topic = writer
        .add_topic_type("/chatter", &ty, &[Qos::reliable(10)])
        .unwrap();
    for index in 0..400_u64 {
        let time = common::T0 + index * common::STEP;
        if index == 300 {
            // A string whose length runs past the message: does not decode.
            writer
                .write_raw(topic, time, &[0, 1, 0, 0, 200, 0, 0, 0, b'x'])
                .unwrap();
            continue;
        }
        let message = Message::from_json(
            &ty,
            &serde_json::json!({ "data": format!("message {index}") }),
        )
        .unwrap();
        writer.write(topic, time, &message).unwrap();
    }
    writer.finish().unwrap();

    let output = tmp.path().join("converted");
    let line = error_line(&bag(&[
        OsStr::new("convert"),
        input.as_os_str(),
        output.as_os_str(),
        OsStr::new("--strict"),
        OsStr::new("--compression"),
        OsStr::new("none"),
    ]));
    assert!(line.contains("/chatter"), "{line}");
    let left: Vec<String> = std::fs::read_dir(tmp.path())
        .unwrap()
        .map(|entry| entry.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        left,
        ["input"],
        "a failed convert leaves nothing beside its input"
    );

    // Without --strict the message is copied as it is, and the bag appears complete.
    let converted = bag(&[
        OsStr::new("convert"),
        input.as_os_str(),
        output.as_os_str(),
        OsStr::new("--compression"),
        OsStr::new("none"),
    ]);
    assert!(converted.status.success(), "{converted:?}");
    let mut left: Vec<String> = std::fs::read_dir(tmp.path())
        .unwrap()
        .map(|entry| entry.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    assert_eq!(left, ["converted", "input"]);
    assert!(output.join("converted_0.mcap").is_file());
    let bag = Bag::open(&output).unwrap();
    assert_eq!(bag.message_count(), 400);
    assert_eq!(bag.metadata().unwrap().message_count, 400);
}
