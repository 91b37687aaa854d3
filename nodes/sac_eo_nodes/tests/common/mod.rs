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
