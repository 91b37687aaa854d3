//! Whether an update allocates: a counting global allocator watches 50 updates (after the
//! first), with the expert term on and on two threads. Every buffer, the matrix products'
//! packing buffers included, is allocated when the agent is built.
mod common;

use nn_engine::counting_alloc::CountingAllocator;
use sac_eo::{SacEo, SacEoConfig};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator::new();

/// Heap allocations in `updates` updates after the first, expert term on, two threads.
fn allocations_per_updates(config: SacEoConfig, updates: usize) -> usize {
    let mut agent = SacEo::new(config, 3, 2).unwrap();
    let trajectory: Vec<Vec<f32>> = (0..20).map(|t| vec![t as f32 * 0.1, 0.0, 1.0]).collect();
    agent.set_expert_trajectories(&[trajectory]).unwrap();
    common::store_drifting_states(&mut agent, 1100, &[0.1, -0.2], 1.0);
    agent.start_trajectory();
    assert!(agent.eps_k() > 0.0);
    agent.update();
    let before = GLOBAL.allocations();
    for _ in 0..updates {
        agent.update();
    }
    GLOBAL.allocations() - before
}

// One test function: the counter is global, so a second test running alongside would add its
// own allocations.
#[test]
fn updates_do_not_allocate() {
    let small = SacEoConfig {
        hidden: 32,
        batch_size: 256,
        expert_batch_size: 32,
        model_batch_size: 64,
        replay_capacity: 2000,
        model_buffer_capacity: 2000,
        learning_starts: 1,
        model_epochs: 1,
        threads: 2,
        ..Default::default()
    };
    let allocations = allocations_per_updates(small.clone(), 50);
    assert_eq!(
        allocations, 0,
        "{allocations} heap allocations in 50 small updates"
    );
    // With expert transitions mixed into D_b (the reward model's step and the labels).
    let expert_replay = SacEoConfig {
        expert_replay_fraction: 0.25,
        ..small.clone()
    };
    let allocations = allocations_per_updates(expert_replay, 50);
    assert_eq!(
        allocations, 0,
        "{allocations} heap allocations in 50 small updates with expert replay"
    );
    // The paper's sizes (256-wide, batch 1024): products cut into k blocks and several tiles.
    let paper = SacEoConfig {
        hidden: 256,
        batch_size: 1024,
        expert_batch_size: 256,
        model_batch_size: 256,
        ..small
    };
    let allocations = allocations_per_updates(paper, 5);
    assert_eq!(
        allocations, 0,
        "{allocations} heap allocations in 5 paper-sized updates"
    );
}
