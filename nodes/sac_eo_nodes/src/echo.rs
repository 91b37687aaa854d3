//! Rendering dynamically decoded messages the way `ros2 topic echo` prints them (YAML, one
//! document per message) and as CSV cells; JSON lines come from `bags::json_line`.

use std::fmt::Write as _;
use std::sync::Arc;

use bags::{Message, MessageType, Value};

/// The definition to decode `ros_type` with: this project's `.msg` texts first (the exact
/// definitions the nodes publish), then as `bag` finds definitions a bag lacks: the share
/// folders of `AMENT_PREFIX_PATH`, then the bags crate's built-in store of common ROS 2 types.
pub fn message_type(ros_type: &str) -> Result<Arc<MessageType>, bags::SchemaError> {
    message_type_with(ros_type, &[])
}

/// [`message_type`] with `msg_paths` (share trees or package folders, as `bag --msg-path`)
/// searched before `AMENT_PREFIX_PATH`.
pub fn message_type_with(
    ros_type: &str,
    msg_paths: &[std::path::PathBuf],
) -> Result<Arc<MessageType>, bags::SchemaError> {
    match sac_eo_msgs::all_definitions()
        .into_iter()
        .find(|(name, _)| name == ros_type)
    {
        Some((name, definition)) => bags::parse_definition(&name, &definition),
        None if msg_paths.is_empty() => {
            bags::TypeRegistry::with_search_path(bags::SearchPath::from_env()).resolve(ros_type)
        }
        None => bags::TypeRegistry::with_search_path(Arc::new(bags::SearchPath::new(msg_paths)))
            .resolve(ros_type),
    }
}

/// A YAML document like `ros2 topic echo` prints, ending with its `---` line.
pub fn yaml_document(message: &Message) -> String {
    let mut out = String::new();
    write_fields(&mut out, message, 0);
    out.push_str("---\n");
    out
}

/// Every leaf field of a message as (dotted name, CSV cell): nested messages flattened, arrays as
/// their JSON text.
pub fn csv_cells(message: &Message) -> Vec<(String, String)> {
    let mut cells = Vec::new();
    collect_cells(&mut cells, "", message);
    cells
}

fn collect_cells(cells: &mut Vec<(String, String)>, prefix: &str, message: &Message) {
    for (field, value) in message.ty.fields.iter().zip(&message.fields) {
        let name = format!("{prefix}{}", field.name);
        match value {
            Value::Message(nested) => collect_cells(cells, &format!("{name}."), nested),
            Value::Array(_) => cells.push((name, csv_quote(&value.to_json()))),
            Value::String(text) => cells.push((name, csv_quote(text))),
            Value::F32(number) => cells.push((name, format!("{number:?}"))),
            Value::F64(number) => cells.push((name, format!("{number:?}"))),
            scalar => cells.push((name, scalar_text(scalar))),
        }
    }
}

fn csv_quote(text: &str) -> String {
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_owned()
    }
}

fn write_fields(out: &mut String, message: &Message, indent: usize) {
    for (field, value) in message.ty.fields.iter().zip(&message.fields) {
        let pad = " ".repeat(indent);
        match value {
            Value::Message(nested) => {
                let _ = writeln!(out, "{pad}{}:", field.name);
                write_fields(out, nested, indent + 2);
            }
            Value::Array(array) if array.is_empty() => {
                let _ = writeln!(out, "{pad}{}: []", field.name);
            }
            Value::Array(array) => {
                let _ = writeln!(out, "{pad}{}:", field.name);
                for element in (0..array.len()).filter_map(|index| array.get(index)) {
                    write_element(out, &element, indent);
                }
            }
            scalar => {
                let _ = writeln!(out, "{pad}{}: {}", field.name, scalar_text(scalar));
            }
        }
    }
}

fn write_element(out: &mut String, element: &Value, indent: usize) {
    let pad = " ".repeat(indent);
    match element {
        Value::Message(nested) => {
            // The first field goes on the dash line, the others line up under it.
            let mut body = String::new();
            write_fields(&mut body, nested, indent + 2);
            let body = body.strip_prefix(&" ".repeat(indent + 2)).unwrap_or(&body);
            let _ = write!(out, "{pad}- {body}");
        }
        scalar => {
            let _ = writeln!(out, "{pad}- {}", scalar_text(scalar));
        }
    }
}

fn float_text(value: f64) -> String {
    if value.is_nan() {
        ".nan".to_owned()
    } else if value.is_infinite() {
        if value > 0.0 { ".inf" } else { "-.inf" }.to_owned()
    } else {
        format!("{value:?}")
    }
}

fn scalar_text(value: &Value) -> String {
    match value {
        Value::Bool(flag) => flag.to_string(),
        Value::I8(v) => v.to_string(),
        Value::U8(v) => v.to_string(),
        Value::I16(v) => v.to_string(),
        Value::U16(v) => v.to_string(),
        Value::I32(v) => v.to_string(),
        Value::U32(v) => v.to_string(),
        Value::I64(v) => v.to_string(),
        Value::U64(v) => v.to_string(),
        Value::F32(v) => float_text(f64::from(*v)),
        Value::F64(v) => float_text(*v),
        Value::String(text) => serde_yaml::to_string(text)
            .map(|yaml| yaml.trim_end().to_owned())
            .unwrap_or_else(|_| format!("{text:?}")),
        Value::Message(_) | Value::Array(_) => {
            unreachable!("containers are written by write_fields")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sac_eo_msgs::{EnvSpec, Header, LearnerStatus, RosMessage, Time};

    fn cdr<M: serde::Serialize>(message: &M) -> Vec<u8> {
        crate::raw::RawCdr::serialize(message)
            .unwrap()
            .to_serialized()
    }

    #[test]
    fn serde_types_decode_dynamically_to_the_same_values() {
        let status = LearnerStatus {
            header: Header {
                stamp: Time { sec: 5, nanosec: 6 },
                frame_id: "base".into(),
            },
            phase: "training".into(),
            env_steps: 12,
            last_episode_return: f64::NAN,
            eps_k: 0.25,
            ..LearnerStatus::default()
        };
        let ty = message_type(&LearnerStatus::ros_type_name()).unwrap();
        let decoded = bags::decode(&ty, &cdr(&status)).unwrap();
        assert_eq!(
            decoded.get("phase"),
            Some(&Value::String("training".into()))
        );
        assert_eq!(decoded.get("env_steps"), Some(&Value::U64(12)));
        let yaml = yaml_document(&decoded);
        assert!(
            yaml.starts_with("header:\n  stamp:\n    sec: 5\n    nanosec: 6\n  frame_id: base\nphase: training\nenv_steps: 12\n"),
            "{yaml}"
        );
        assert!(yaml.contains("last_episode_return: .nan\n"), "{yaml}");
        assert!(yaml.contains("eps_k: 0.25\n"), "{yaml}");
        assert!(yaml.ends_with("dropped_expert_states: 0\n---\n"), "{yaml}");
        let line = bags::json_line(
            "/learner/status",
            9,
            "sac_eo_msgs/msg/LearnerStatus",
            &decoded,
        );
        let parsed: serde_json::Value = serde_json::from_str(&line).unwrap();
        assert_eq!(parsed["msg"]["phase"], "training");
        assert_eq!(parsed["msg"]["last_episode_return"], "NaN");
        assert_eq!(parsed["log_time_ns"], 9);
    }

    #[test]
    fn csv_cells_flatten_nested_fields() {
        let spec = EnvSpec {
            task: "a,b".into(),
            action_low: vec![-1.0, 0.5],
            control_timestep: f64::NAN,
            ..EnvSpec::default()
        };
        let ty = message_type(&EnvSpec::ros_type_name()).unwrap();
        let cells = csv_cells(&bags::decode(&ty, &cdr(&spec)).unwrap());
        let names: Vec<&str> = cells.iter().map(|(name, _)| name.as_str()).collect();
        assert_eq!(
            &names[..4],
            [
                "header.stamp.sec",
                "header.stamp.nanosec",
                "header.frame_id",
                "bridge_id"
            ]
        );
        let cell = |name: &str| cells.iter().find(|(n, _)| n == name).unwrap().1.clone();
        assert_eq!(cell("task"), "\"a,b\"");
        assert_eq!(cell("action_low"), "\"[-1.0, 0.5]\"");
        assert_eq!(cell("control_timestep"), "NaN");
        assert_eq!(cell("num_envs"), "0");
    }

    #[test]
    fn arrays_render_as_yaml_lists() {
        let spec = EnvSpec {
            observation_names: vec!["x".into(), "".into()],
            action_low: vec![-1.0],
            action_high: vec![],
            ..EnvSpec::default()
        };
        let ty = message_type(&EnvSpec::ros_type_name()).unwrap();
        let yaml = yaml_document(&bags::decode(&ty, &cdr(&spec)).unwrap());
        assert!(yaml.contains("observation_names:\n- x\n- ''\n"), "{yaml}");
        assert!(
            yaml.contains("action_low:\n- -1.0\naction_high: []\n"),
            "{yaml}"
        );
    }

    #[test]
    fn unknown_types_are_reported() {
        let error = message_type("nobody_msgs/msg/Nothing").unwrap_err();
        assert!(error.to_string().contains("nobody_msgs"), "{error}");
        assert!(message_type("std_msgs/msg/String").is_ok());
    }

    #[test]
    fn msg_paths_supply_types_the_store_lacks() {
        let root = std::env::temp_dir().join(format!("echo-msg-path-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        std::fs::create_dir_all(root.join("acme_msgs/msg")).unwrap();
        std::fs::write(
            root.join("acme_msgs/msg/Gauge.msg"),
            "float32 level\nstring unit\n",
        )
        .unwrap();
        assert!(message_type("acme_msgs/msg/Gauge").is_err());
        let ty = message_type_with("acme_msgs/msg/Gauge", std::slice::from_ref(&root)).unwrap();
        assert_eq!(ty.fields[1].type_text(), "string");
        // The suite's own types still come from its .msg texts; common ones from the store.
        message_type_with(&EnvSpec::ros_type_name(), std::slice::from_ref(&root)).unwrap();
        message_type_with("std_msgs/msg/String", std::slice::from_ref(&root)).unwrap();
        std::fs::remove_dir_all(&root).unwrap();
    }
}
