//! Helpers shared by the DDS integration tests: real participants on loopback, on the test
//! domains 20-29 that are reserved for this crate's tests.

#![allow(dead_code)] // each test binary uses its own subset

use std::future::Future;
use std::time::{Duration, Instant};

use futures::FutureExt;
use ros2_client::Subscription;
use sac_eo_nodes::dds::{DdsNode, DdsOptions};
use serde::de::DeserializeOwned;

pub fn node_on(domain_id: u16, name: &str) -> DdsNode {
    let options = DdsOptions {
        domain_id,
        ..DdsOptions::default()
    };
    DdsNode::new(&options, "/", name).expect("DDS node on loopback")
}

/// Runs `future` to completion or panics after `timeout`, naming `what` waited for.
pub fn within<T>(timeout: Duration, what: &str, future: impl Future<Output = T>) -> T {
    smol::block_on(async {
        futures::select! {
            value = future.fuse() => value,
            _ = FutureExt::fuse(smol::Timer::after(timeout)) => panic!("timed out after {timeout:?} waiting for {what}"),
        }
    })
}

/// The next sample of `subscription`, polling until `deadline`.
pub fn take_until<M: DeserializeOwned + 'static>(
    subscription: &Subscription<M>,
    deadline: Instant,
) -> Option<M> {
    loop {
        match subscription.take() {
            Ok(Some((message, _))) => return Some(message),
            Ok(None) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(1)),
            Ok(None) => return None,
            Err(error) => panic!("cannot take a sample: {error}"),
        }
    }
}

/// A child process that is killed and reaped if the test panics before it exits.
pub struct ChildGuard(pub std::process::Child);

impl ChildGuard {
    pub fn spawn(command: &mut std::process::Command) -> Self {
        Self(command.spawn().expect("the binary starts"))
    }
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            let _ = self.0.kill();
        }
        let _ = self.0.wait();
    }
}

/// A new uncompressed bag at `path` with the topic `/expert/state` (ExpertState) added.
pub fn expert_bag_writer(path: &std::path::Path) -> (bags::BagWriter, bags::TopicId) {
    use sac_eo_msgs::RosMessage;
    let _ = std::fs::remove_dir_all(path);
    let options = bags::WriterOptions {
        compression: bags::Compression::None,
        ..bags::WriterOptions::default()
    };
    let mut writer = bags::BagWriter::create(path, options).unwrap();
    let topic = writer
        .add_topic(
            "/expert/state",
            &sac_eo_msgs::ExpertState::ros_type_name(),
            &sac_eo_msgs::ExpertState::full_definition(),
            &[bags::Qos::reliable(1000)],
        )
        .unwrap();
    (writer, topic)
}

/// A message as rosbag2 stores it: little-endian CDR with its encapsulation header.
pub fn serialized<M: serde::Serialize>(message: &M) -> Vec<u8> {
    sac_eo_nodes::raw::RawCdr::serialize(message)
        .unwrap()
        .to_serialized()
}
