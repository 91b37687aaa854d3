//! rosbag2 recordings of any robot: reading (MCAP, sqlite3, split bags, metadata v1-9), ros2msg
//! schemas, dynamic CDR decoding and encoding, MCAP writing, and expert state extraction.
//!
//! ```no_run
//! use bags::{Bag, MessageFilter};
//! let bag = Bag::open("recording/").unwrap();
//! for topic in 0..bag.topics().len() {
//!     let ty = bag.message_type(topic).unwrap().ty;
//!     for m in bag.messages(&MessageFilter::topics([bag.topics()[topic].name.clone()])) {
//!         println!("{}", bags::decode(&ty, m.data).unwrap().to_json());
//!     }
//! }
//! ```

mod bag;
mod builtin;
pub mod cdr;
mod error;
#[doc(hidden)]
pub mod fuzzing;
pub mod input_file;
mod lookup;
mod mcap_read;
pub mod metadata;
pub mod schema;
pub mod states;
mod storage;
pub mod value;
mod writer;

pub use bag::{Bag, BagMessage, MessageFilter, OpenOptions, ResolvedType, StorageKind, Topic};
pub use cdr::{decode, decode_into, encode};
pub use error::{BagError, DecodeError, EncodeError, SchemaError};
pub use lookup::SearchPath;
pub use metadata::{Metadata, Qos, QosTime};
pub use schema::{MessageType, TypeRegistry, TypeSource};
pub use states::{
    load_expert_states, load_expert_states_with, Assembler, ExpertStates, Mapping, StatesError,
    Summary, Trajectory,
};
pub use value::{Array, Message, Value};
pub use writer::{BagWriter, Compression, TopicId, WriterOptions};

/// Parse `definition` (ros2msg text with its `MSG:` dependencies) and resolve `type_name`,
/// falling back to the built-in store for types the text does not define.
pub fn parse_definition(
    type_name: &str,
    definition: &str,
) -> Result<std::sync::Arc<MessageType>, SchemaError> {
    let mut registry = TypeRegistry::new();
    registry.add_definition(type_name, definition)?;
    registry.resolve(type_name)
}

/// A type from the built-in store (common ROS 2 types and this project's sac_eo_msgs).
pub fn builtin_type(type_name: &str) -> Result<std::sync::Arc<MessageType>, SchemaError> {
    TypeRegistry::builtin().resolve(type_name)
}

/// One `bag echo --json` line (without the newline):
/// `{"topic": ..., "log_time_ns": <int>, "type": "pkg/msg/Name", "msg": {...}}`.
pub fn json_line(topic: &str, log_time_ns: u64, type_name: &str, message: &Message) -> String {
    let mut line = String::with_capacity(128);
    line.push_str("{\"topic\": ");
    value::write_json_string(&mut line, topic);
    line.push_str(", \"log_time_ns\": ");
    line.push_str(&log_time_ns.to_string());
    line.push_str(", \"type\": ");
    value::write_json_string(&mut line, type_name);
    line.push_str(", \"msg\": ");
    value::write_message(&mut line, message);
    line.push('}');
    line
}
