//! Whether an update allocates: a counting global allocator watches 50 updates (after the
//! first), with the expert term on and on two threads. Every buffer, the matrix products'
//! packing buffers included, is allocated when the agent is built.
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

mod common;

use sac_eo::{SacEo, SacEoConfig};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn updates_do_not_allocate() {
    let config = SacEoConfig {
        hidden: 32,
        batch_size: 256,
        expert_batch_size: 32,
        model_batch_size: 64,
        replay_capacity: 1000,
        model_buffer_capacity: 1000,
        learning_starts: 1,
        threads: 2,
        ..Default::default()
    };
    let mut agent = SacEo::new(config, 3, 2).unwrap();
    let trajectory: Vec<Vec<f32>> = (0..20).map(|t| vec![t as f32 * 0.1, 0.0, 1.0]).collect();
    agent.set_expert_trajectories(&[trajectory]).unwrap();
    common::store_drifting_states(&mut agent, 300, &[0.1, -0.2], 1.0);
    agent.start_trajectory();
    assert!(agent.eps_k() > 0.0);
    agent.update();
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    for _ in 0..50 {
        agent.update();
    }
    let allocations = ALLOCATIONS.load(Ordering::Relaxed) - before;
    assert_eq!(
        allocations, 0,
        "{allocations} heap allocations in 50 updates"
    );
}
