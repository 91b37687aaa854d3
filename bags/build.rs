//! The built-in store embeds this project's own interface package, the `.msg` files of
//! `msgs/msg/` beside this crate (`src/builtin.rs`, `include_str!`). They lie outside this
//! package, so they are declared here: cargo reruns this script, and rebuilds bags, whenever a
//! file in that folder changes, is added or is removed.

use std::path::Path;

fn main() {
    let msg_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../msgs/msg");
    let entries = std::fs::read_dir(&msg_dir).unwrap_or_else(|error| {
        panic!(
            "bags embeds the sac_eo_msgs definitions from {}: {error}",
            msg_dir.display()
        )
    });
    println!("cargo:rerun-if-changed={}", msg_dir.display());
    for entry in entries {
        let path = entry.expect("reading msgs/msg").path();
        if path.extension().is_some_and(|ext| ext == "msg") {
            println!("cargo:rerun-if-changed={}", path.display());
        }
    }
    println!("cargo:rerun-if-changed=build.rs");
}
