//! The Rust nodes' DDS sockets, read from /proc: by default every one of the learner, `topic` and
//! `bag_replay` is bound to 127.0.0.1, so nothing on another interface can reach them; pinned to
//! one LAN address (`dds_networks`, `--network`) they bind that address (and a joined multicast
//! group) only.

mod common;

use std::collections::BTreeSet;
use std::net::Ipv4Addr;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const LEARNER: &str = env!("CARGO_BIN_EXE_learner");
const TOPIC: &str = env!("CARGO_BIN_EXE_topic");
const BAG_REPLAY: &str = env!("CARGO_BIN_EXE_bag_replay");
// Domains are unique within a test binary; test binaries run one after the other.
const DOMAIN: u16 = 23; // and 24

/// The local (address, port) of every UDP socket process `pid` holds, IPv4 and IPv6 (as text).
fn udp_binds(pid: u32) -> Vec<(String, u16)> {
    let inodes: BTreeSet<String> = std::fs::read_dir(format!("/proc/{pid}/fd"))
        .unwrap()
        .filter_map(|fd| std::fs::read_link(fd.ok()?.path()).ok())
        .filter_map(|link| {
            let link = link.to_string_lossy().into_owned();
            Some(link.strip_prefix("socket:[")?.strip_suffix(']')?.to_owned())
        })
        .collect();
    let mut binds = Vec::new();
    for table in ["udp", "udp6"] {
        let text = std::fs::read_to_string(format!("/proc/{pid}/net/{table}")).unwrap();
        for row in text.lines().skip(1) {
            let cells: Vec<&str> = row.split_whitespace().collect();
            if !inodes.contains(cells[9]) {
                continue;
            }
            let (address, port) = cells[1].split_once(':').unwrap();
            let port = u16::from_str_radix(port, 16).unwrap();
            let address = if table == "udp" {
                // /proc writes the address as one little-endian 32-bit number.
                let raw = u32::from_str_radix(address, 16).unwrap();
                Ipv4Addr::from(raw.to_le_bytes()).to_string()
            } else {
                format!("[{address}]")
            };
            binds.push((address, port));
        }
    }
    binds.sort();
    binds
}

/// The sockets of the process `command` starts, once its participant has opened them (three or
/// more, unchanged for half a second), then the process is killed.
fn sockets_of(name: &str, command: &mut Command) -> Vec<(String, u16)> {
    let mut child = common::ChildGuard::spawn(command.stdout(Stdio::null()).stderr(Stdio::null()));
    let pid = child.0.id();
    let deadline = Instant::now() + Duration::from_secs(30);
    let mut last = Vec::new();
    loop {
        assert!(child.0.try_wait().unwrap().is_none(), "{name} exited early");
        let binds = udp_binds(pid);
        if binds.len() >= 3 && binds == last {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "{name}: sockets {binds:?} after 30 s"
        );
        last = binds;
        std::thread::sleep(Duration::from_millis(500));
    }
    child.0.kill().unwrap();
    last
}

fn commands(run_dir: &Path, network: Option<&str>) -> Vec<(&'static str, Command)> {
    // One domain per test: the two run at once.
    let domain = if network.is_some() {
        DOMAIN + 1
    } else {
        DOMAIN
    };
    let mut learner = Command::new(LEARNER);
    learner
        .args(["--ros-args", "-p"])
        .arg(format!("run_dir:={}", run_dir.display()))
        .args(["-p", &format!("domain_id:={domain}")]);
    let mut topic = Command::new(TOPIC);
    topic.args(["--domain-id", &domain.to_string()]);
    let mut replay = Command::new(BAG_REPLAY);
    replay
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../bags/experts/point_mass-easy"))
        .args(["--loop", "--topics", "/expert/state"])
        .args(["--domain-id", &domain.to_string()]);
    if let Some(network) = network {
        learner.args(["-p", &format!("dds_networks:=[{network}]")]);
        topic.args(["--network", network]);
        replay.args(["--network", network]);
    }
    topic.args(["echo", "/learner/status"]);
    vec![
        ("learner", learner),
        ("topic", topic),
        ("bag_replay", replay),
    ]
}

#[test]
fn every_socket_of_the_rust_nodes_is_bound_to_loopback_by_default() {
    let dir = std::env::temp_dir().join(format!("sac_eo_loopback_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    for (name, mut command) in commands(&dir.join("run"), None) {
        let binds = sockets_of(name, &mut command);
        eprintln!("{name}: {binds:?}");
        assert!(
            binds.iter().all(|(address, _)| address == "127.0.0.1"),
            "{name} has sockets bound elsewhere than 127.0.0.1: {binds:?}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// This host's first IPv4 address that is not loopback, if any.
fn lan_address() -> Option<String> {
    let output = Command::new("ip")
        .args(["-4", "-o", "addr", "show", "scope", "global"])
        .output()
        .ok()?;
    let text = String::from_utf8_lossy(&output.stdout);
    let cidr = text
        .split_whitespace()
        .skip_while(|word| *word != "inet")
        .nth(1)?;
    Some(cidr.split('/').next()?.to_owned())
}

#[test]
fn pinned_to_one_lan_address_the_rust_nodes_bind_only_it() {
    let Some(lan) = lan_address() else {
        eprintln!("no IPv4 address but loopback on this host: nothing to pin to, skipped");
        return;
    };
    let dir = std::env::temp_dir().join(format!("sac_eo_lan_bind_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    for (name, mut command) in commands(&dir.join("run"), Some(&lan)) {
        let binds = sockets_of(name, &mut command);
        eprintln!("{name} pinned to {lan}: {binds:?}");
        // A multicast-capable interface adds listeners bound to the RTPS group, not to any.
        assert!(
            binds
                .iter()
                .all(|(address, _)| *address == lan || address == "239.255.0.1"),
            "{name} pinned to {lan} has other sockets: {binds:?}"
        );
        assert!(
            binds.iter().any(|(address, _)| *address == lan),
            "{binds:?}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
