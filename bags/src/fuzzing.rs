//! Fuzz entry points, shared by the cargo-fuzz targets (bags/fuzz) and the bounded-iteration
//! test that runs in CI. Each panics only when a property of the crate is broken.

use std::sync::{Arc, OnceLock};

use crate::schema::{MessageType, TypeRegistry};
use crate::value::Message;

/// Parse arbitrary text as a definition; what parses must render and re-parse identically.
pub fn schema(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    let mut registry = TypeRegistry::without_builtin();
    if registry.add_definition("fuzz/msg/Root", &text).is_err() {
        return;
    }
    let Ok(ty) = registry.resolve("fuzz/msg/Root") else {
        return;
    };
    let rendered = ty.definition_text();
    let again = crate::parse_definition("fuzz/msg/Root", &rendered)
        .unwrap_or_else(|e| panic!("rendered definition does not parse: {e}\n{rendered}"));
    assert_eq!(again.definition_text(), rendered, "rendering is not stable");
}

/// Parse arbitrary text as a `ros2idl` definition of `fuzz/msg/Root`; what parses must render
/// as ros2msg text that parses to the same fields and constants.
pub fn idl(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    let mut registry = TypeRegistry::new();
    if registry.add_idl_definition("fuzz/msg/Root", &text).is_err() {
        return;
    }
    let Ok(ty) = registry.resolve("fuzz/msg/Root") else {
        return;
    };
    let rendered = ty.definition_text();
    let again = crate::parse_definition("fuzz/msg/Root", &rendered)
        .unwrap_or_else(|e| panic!("rendered IDL type does not parse: {e}\n{rendered}"));
    let layout = |t: &MessageType| {
        let fields: Vec<String> = t
            .fields
            .iter()
            .map(|f| format!("{} {}", f.type_text(), f.name))
            .collect();
        let constants: Vec<String> = t
            .constants
            .iter()
            .map(|c| format!("{} {}={}", c.type_text, c.name, c.value))
            .collect();
        (fields, constants)
    };
    assert_eq!(layout(&again), layout(&ty), "{rendered}");
}

const CUSTOM: &str = "\
std_msgs/Header header
wstring wide
string<=4 short
int8[3] fixed
uint16[<=2] bounded
Nested[] nested
bool flag
================================================================================
MSG: fuzz/Nested
float32 x
int64[] ys
string[2] names
";

fn types() -> &'static [Arc<MessageType>] {
    static TYPES: OnceLock<Vec<Arc<MessageType>>> = OnceLock::new();
    TYPES.get_or_init(|| {
        let mut types: Vec<Arc<MessageType>> = [
            "sensor_msgs/msg/JointState",
            "nav_msgs/msg/Odometry",
            "rcl_interfaces/msg/ParameterEvent",
            "std_msgs/msg/Float64MultiArray",
            "std_msgs/msg/Empty",
        ]
        .iter()
        .map(|n| crate::builtin_type(n).expect("built-in type"))
        .collect();
        types.push(crate::parse_definition("fuzz/msg/Custom", CUSTOM).expect("fuzz type parses"));
        types
    })
}

/// Decode arbitrary bytes (the first byte picks the type); what decodes must encode, and
/// encoding what that decodes to must give the same bytes.
pub fn cdr(data: &[u8]) {
    let Some((&pick, payload)) = data.split_first() else {
        return;
    };
    let types = types();
    let ty = &types[pick as usize % types.len()];
    let Ok(message) = crate::decode(ty, payload) else {
        return;
    };
    let Ok(bytes) = crate::encode(&message, payload.get(1) == Some(&0)) else {
        // Bounds are checked on encoding only: a sequence past its bound decodes but is refused.
        return;
    };
    let again = crate::decode(ty, &bytes).expect("encoded bytes decode");
    let bytes_again = crate::encode(&again, payload.get(1) == Some(&0)).expect("re-encodes");
    assert_eq!(bytes, bytes_again, "CDR round trip is not stable");
    // Decoding into a message left over from an earlier input must give the same value.
    PREVIOUS.with(|previous| {
        let mut previous = previous.borrow_mut();
        let slot = previous
            .entry(ty.name.clone())
            .or_insert_with(|| Message::unfilled(ty));
        crate::decode_into(ty, payload, slot).expect("decodes as it did fresh");
        let reused = crate::encode(slot, payload.get(1) == Some(&0)).expect("re-encodes");
        assert_eq!(
            reused, bytes,
            "decode_into a used message differs from a fresh decode"
        );
    });
}

thread_local! {
    static PREVIOUS: std::cell::RefCell<std::collections::HashMap<String, Message>> = Default::default();
}
