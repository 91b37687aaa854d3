//! A run saved and resumed halfway ends bit for bit where an uninterrupted run ends.
mod common;

use common::{expert_trajectories, small_config, PointMass, EPISODE_STEPS};
use sac_eo::SacEo;

fn fresh_agent() -> SacEo {
    let mut config = small_config(5);
    config.hidden = 32;
    config.batch_size = 32;
    config.expert_batch_size = 16;
    config.model_batch_size = 32;
    config.model_buffer_capacity = 300;
    config.learning_starts = 100;
    config.model_epochs = 2;
    config.threads = 2;
    let mut agent = SacEo::new(config, 4, 2).unwrap();
    agent
        .set_expert_trajectories(&expert_trajectories(2, 3).0)
        .unwrap();
    agent
}

fn files(dir: &std::path::Path) -> Vec<(String, Vec<u8>)> {
    let mut names: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    names.sort();
    names
        .into_iter()
        .map(|n| (n.clone(), std::fs::read(dir.join(&n)).unwrap()))
        .collect()
}

#[test]
fn resumed_run_continues_bit_for_bit() {
    let half = 6 * EPISODE_STEPS as u64;
    let tmp = std::env::temp_dir().join(format!("sac_eo_checkpoint_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);

    let mut uninterrupted = fresh_agent();
    let mut env = PointMass::new(11);
    sac_eo::env::train(&mut uninterrupted, &mut env, 2 * half, |_, _| true).unwrap();
    assert!(uninterrupted.counters().updates > 0 && uninterrupted.eps_k() > 0.0);
    uninterrupted
        .save(&tmp.join("uninterrupted"), true)
        .unwrap();

    let mut first_half = fresh_agent();
    let mut env = PointMass::new(11);
    sac_eo::env::train(&mut first_half, &mut env, half, |_, _| true).unwrap();
    first_half.save(&tmp.join("halfway"), true).unwrap();
    drop(first_half);
    let mut resumed = SacEo::load(&tmp.join("halfway")).unwrap();
    sac_eo::env::train(&mut resumed, &mut env, half, |_, _| true).unwrap();
    resumed.save(&tmp.join("resumed"), true).unwrap();

    let expected = files(&tmp.join("uninterrupted"));
    let got = files(&tmp.join("resumed"));
    assert_eq!(expected.len(), 4);
    for ((name, a), (_, b)) in expected.iter().zip(&got) {
        assert!(a == b, "{name} differs after resume");
    }
    // The halfway checkpoint really is an earlier state, so the comparison can fail.
    assert_ne!(files(&tmp.join("halfway"))[3].1, expected[3].1);

    // Without the replay buffers the checkpoint still loads, with empty buffers.
    first_half_without_replay(&tmp);
    std::fs::remove_dir_all(&tmp).unwrap();
}

fn first_half_without_replay(tmp: &std::path::Path) {
    let mut agent = fresh_agent();
    let mut env = PointMass::new(11);
    sac_eo::env::train(&mut agent, &mut env, EPISODE_STEPS as u64, |_, _| true).unwrap();
    agent.save(&tmp.join("no_replay"), false).unwrap();
    let loaded = SacEo::load(&tmp.join("no_replay")).unwrap();
    assert_eq!(loaded.diagnostics().replay_len, 0);
    assert_eq!(loaded.counters(), agent.counters());
}

#[test]
fn corrupt_checkpoint_is_a_clear_error() {
    let tmp = std::env::temp_dir().join(format!("sac_eo_corrupt_{}", std::process::id()));
    let agent = fresh_agent();
    agent.save(&tmp, false).unwrap();
    std::fs::write(tmp.join("weights.safetensors"), b"not a safetensors file").unwrap();
    let err = SacEo::load(&tmp).err().unwrap().to_string();
    assert!(err.contains("weights.safetensors"), "{err}");
    std::fs::remove_dir_all(&tmp).unwrap();
    let err = SacEo::load(&tmp).err().unwrap().to_string();
    assert!(err.contains("state.json"), "{err}");
}
