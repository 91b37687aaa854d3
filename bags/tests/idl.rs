//! `ros2idl` definitions: the IDL that rosidl generates (ROS 2 Jazzy's test_msgs `.idl` files,
//! `testdata/idl/test_msgs`, next to the `.msg` files they were generated from) parses to the
//! same layouts, constants and defaults as the `.msg` files; rosbag2's `IDL:` block layout; `.idl`
//! files in share trees; unsupported IDL named.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use bags::{decode, encode, Message, MessageType, SearchPath, TypeRegistry};
use serde_json::json;

fn test_msgs() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("testdata/idl/test_msgs")
}

/// Every interface of test_msgs (name, kind): its .msg/.srv/.action and .idl exist.
fn interfaces() -> Vec<(String, &'static str)> {
    let mut out = Vec::new();
    for (kind, ext) in [("msg", "msg"), ("srv", "srv"), ("action", "action")] {
        let mut names: Vec<String> = std::fs::read_dir(test_msgs().join(kind))
            .unwrap()
            .filter_map(|e| {
                let p = e.unwrap().path();
                (p.extension().unwrap() == ext)
                    .then(|| p.file_stem().unwrap().to_str().unwrap().to_string())
            })
            .collect();
        names.sort();
        out.extend(names.into_iter().map(|n| (n, kind)));
    }
    out
}

fn parts(name: &str, kind: &str) -> Vec<String> {
    let suffixes: &[&str] = match kind {
        "srv" => &["_Request", "_Response", "_Event"],
        "action" => &["_Goal", "_Result", "_Feedback"],
        _ => &[""],
    };
    suffixes
        .iter()
        .map(|s| format!("test_msgs/{kind}/{name}{s}"))
        .collect()
}

/// Field lines and constants, nested types by name (compared recursively by the caller).
fn layout(ty: &MessageType) -> (Vec<String>, Vec<String>) {
    let fields = ty
        .fields
        .iter()
        .map(|f| format!("{} {}", f.type_text(), f.name))
        .collect();
    let constants = ty
        .constants
        .iter()
        .map(|c| format!("{} {}={}", c.type_text, c.name, c.value))
        .collect();
    (fields, constants)
}

/// rosidl writes a .msg `char` as IDL `uint8`, and leaves bounded `wstring` fields out of the
/// IDL (a comment says so); apart from these, the layouts are the same.
fn msg_layout_as_idl(ty: &MessageType) -> (Vec<String>, Vec<String>) {
    let (fields, constants) = layout(ty);
    let char_as_uint8 = |s: String| s.replacen("char", "uint8", 1);
    (
        fields
            .into_iter()
            .filter(|f| !f.starts_with("wstring<="))
            .map(|f| {
                if f.starts_with("char") {
                    char_as_uint8(f)
                } else {
                    f
                }
            })
            .collect(),
        constants
            .into_iter()
            .filter(|c| !c.starts_with("wstring"))
            .map(|c| {
                if c.starts_with("char") {
                    char_as_uint8(c)
                } else {
                    c
                }
            })
            .collect(),
    )
}

#[test]
fn rosidl_generated_idl_parses_to_the_msg_layouts() {
    let dir = tempfile::tempdir().unwrap();
    // Two share trees: one with only the .msg/.srv/.action files, one with only the .idl files.
    let (msg_share, idl_share) = (dir.path().join("msg"), dir.path().join("idl"));
    for (name, kind) in interfaces() {
        for (share, ext) in [(&msg_share, kind), (&idl_share, "idl")] {
            let to = share.join("test_msgs").join(kind);
            std::fs::create_dir_all(&to).unwrap();
            let file = format!("{name}.{ext}");
            std::fs::copy(test_msgs().join(kind).join(&file), to.join(&file)).unwrap();
        }
    }
    let from_msg = TypeRegistry::with_search_path(Arc::new(SearchPath::only(&[msg_share])));
    let from_idl = TypeRegistry::with_search_path(Arc::new(SearchPath::only(&[idl_share])));
    let mut checked = 0;
    for (name, kind) in interfaces() {
        for type_name in parts(&name, kind) {
            let a = from_msg
                .resolve(&type_name)
                .unwrap_or_else(|e| panic!("{e}"));
            let b = from_idl
                .resolve(&type_name)
                .unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(layout(&b), msg_layout_as_idl(&a), "{type_name}");
            // Defaults (IDL `@default (value=...)`, arrays as "(a, b)") give the same message.
            if !type_name.ends_with("WStrings") {
                assert_eq!(
                    Message::default_for(&b).to_json(),
                    Message::default_for(&a).to_json(),
                    "{type_name}"
                );
            }
            checked += 1;
        }
    }
    assert!(checked >= 25, "{checked}");
}

#[test]
fn defaults_and_constants_come_through_the_idl() {
    let text = std::fs::read_to_string(test_msgs().join("msg/Arrays.idl")).unwrap();
    let mut registry = TypeRegistry::new();
    for dep in ["BasicTypes", "Constants", "Defaults"] {
        let idl = std::fs::read_to_string(test_msgs().join(format!("msg/{dep}.idl"))).unwrap();
        registry
            .add_idl_definition(&format!("test_msgs/msg/{dep}"), &idl)
            .unwrap();
    }
    registry
        .add_idl_definition("test_msgs/msg/Arrays", &text)
        .unwrap();
    let arrays = registry.resolve("test_msgs/msg/Arrays").unwrap();
    let defaults = Message::default_for(&arrays);
    let json: serde_json::Value = serde_json::from_str(&defaults.to_json()).unwrap();
    assert_eq!(json["byte_values_default"], json!([0, 1, 255]));
    assert_eq!(json["bool_values_default"], json!([false, true, false]));
    assert_eq!(
        json["string_values_default"],
        json!(["", "max value", "min value"])
    );
    assert_eq!(
        json["uint64_values_default"],
        json!([0u64, 1u64, 18446744073709551615u64])
    );
    assert_eq!(json["float32_values_default"], json!([1.125, 0.0, -1.125]));
    assert_eq!(json["defaults_values"][0]["int8_value"], json!(-50));
    let constants = registry.resolve("test_msgs/msg/Constants").unwrap();
    assert!(
        constants.fields.is_empty(),
        "the placeholder member is dropped"
    );
    let c: Vec<String> = constants
        .constants
        .iter()
        .map(|c| format!("{} {}={}", c.type_text, c.name, c.value))
        .collect();
    assert_eq!(c[0], "bool BOOL_CONST=true");
    assert_eq!(c[1], "byte BYTE_CONST=50");
    assert_eq!(c[5], "int8 INT8_CONST=-50");
    // Encoded and decoded through the IDL-made type, and again through its ros2msg text.
    let bytes = encode(&defaults, false).unwrap();
    assert_eq!(
        decode(&arrays, &bytes).unwrap().to_json(),
        defaults.to_json()
    );
    let again = bags::parse_definition("test_msgs/msg/Arrays", &arrays.definition_text()).unwrap();
    assert_eq!(
        decode(&again, &bytes).unwrap().to_json(),
        defaults.to_json()
    );
}

/// rosbag2's `ros2idl` layout: every IDL text after a `===` line and an `IDL: name` line.
fn rosbag2_idl(names: &[&str]) -> String {
    names
        .iter()
        .map(|n| {
            let text = std::fs::read_to_string(test_msgs().join(format!("msg/{n}.idl"))).unwrap();
            format!("{}\nIDL: test_msgs/msg/{n}\n{text}", "=".repeat(80))
        })
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn rosbag2_idl_blocks_in_any_order() {
    let text = rosbag2_idl(&["Builtins", "Nested", "BasicTypes"]);
    for root in ["test_msgs/msg/Nested", "test_msgs/msg/Builtins"] {
        let mut registry = TypeRegistry::without_builtin();
        if root.ends_with("Builtins") {
            // builtin_interfaces is not in the text: it must come from somewhere else.
            let err = registry
                .add_idl_definition(root, &text)
                .and_then(|_| registry.resolve(root))
                .unwrap_err();
            assert!(
                err.to_string().contains("builtin_interfaces/msg/Duration"),
                "{err}"
            );
            continue;
        }
        registry.add_idl_definition(root, &text).unwrap();
        let ty = registry.resolve(root).unwrap();
        assert_eq!(ty.fields[0].type_text(), "test_msgs/BasicTypes", "{ty:?}");
    }
    // With the built-in store to complete it, Builtins resolves too.
    let mut registry = TypeRegistry::new();
    registry
        .add_idl_definition("test_msgs/msg/Builtins", &text)
        .unwrap();
    let ty = registry.resolve("test_msgs/msg/Builtins").unwrap();
    assert_eq!(ty.fields[1].type_text(), "builtin_interfaces/Time");
    // A text that does not define the type it is stored for is an error naming both.
    let err = TypeRegistry::new()
        .add_idl_definition("test_msgs/msg/Arrays", &text)
        .unwrap_err()
        .to_string();
    assert!(err.contains("no struct test_msgs/msg/Arrays"), "{err}");
}

#[test]
fn hand_written_idl_and_its_errors() {
    let text = r#"
        /* a block
           comment */
        module acme { module msg {
          module Pose2D_Constants { const string FRAME = "map"; const int32 LIMIT = -7; };
          typedef double double__3[3];
          @verbatim (language="comment", text="x, y" "and yaw")
          struct Pose2D {
            double__3 xyt;                      // fixed array through a typedef
            sequence<string<8>, 4> names;       // bounded sequence of bounded strings
            @default (value="base")
            string frame;
            unsigned long long count;
            long a, b;                          // two declarators
          };
        }; };
    "#;
    let mut registry = TypeRegistry::new();
    registry.add_idl_definition("acme/Pose2D", text).unwrap();
    let ty = registry.resolve("acme/msg/Pose2D").unwrap();
    assert_eq!(
        layout(&ty),
        (
            vec![
                "float64[3] xyt".to_string(),
                "string<=8[<=4] names".to_string(),
                "string frame".to_string(),
                "uint64 count".to_string(),
                "int32 a".to_string(),
                "int32 b".to_string(),
            ],
            vec!["string FRAME=map".to_string(), "int32 LIMIT=-7".to_string()],
        )
    );
    assert_eq!(ty.fields[2].default.as_deref(), Some("\"base\""));
    let msg = Message::default_for(&ty);
    assert!(
        msg.to_json().contains("\"frame\": \"base\""),
        "{}",
        msg.to_json()
    );

    for (bad, reason) in [
        (
            "module a { module msg { enum E { X }; }; };",
            "`enum` is not supported",
        ),
        (
            "module a { module msg { struct S { wchar c; }; }; };",
            "`wchar` is not supported",
        ),
        (
            "module a { module msg { struct S { long m[2][3]; }; }; };",
            "multi-dimensional arrays",
        ),
        (
            "module a { module msg { struct S { long double d; }; }; };",
            "`long double` is not supported",
        ),
        (
            "module a { module msg { struct S { long x; }; };",
            "expected",
        ),
        (
            "module a { module msg { struct S { string s = \"x; }; }; };",
            "unterminated string",
        ),
    ] {
        let err = TypeRegistry::new()
            .add_idl_definition("a/msg/S", bad)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains(reason) && err.contains("a/msg/S"),
            "{bad}: {err}"
        );
    }
}
