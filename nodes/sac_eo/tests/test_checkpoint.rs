//! A run saved and resumed halfway ends bit for bit where an uninterrupted run ends.
mod common;

use common::{expert_trajectories, small_config, PointMass, EPISODE_STEPS};
use sac_eo::{SacEo, SacEoConfig};

fn fresh_agent() -> SacEo {
    fresh_agent_with(|_| {})
}

fn fresh_agent_with(adjust: impl Fn(&mut SacEoConfig)) -> SacEo {
    let mut config = small_config(5);
    config.hidden = 32;
    config.batch_size = 32;
    config.expert_batch_size = 16;
    config.model_batch_size = 32;
    config.model_buffer_capacity = 300;
    config.learning_starts = 100;
    config.model_epochs = 2;
    config.threads = 2;
    adjust(&mut config);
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
    resumed_run_continues_bit_for_bit_with(|_| {}, "default");
}

/// With the reward model of expert replay too (its weights and Adam moments are saved).
#[test]
fn resumed_run_with_expert_replay_continues_bit_for_bit() {
    resumed_run_continues_bit_for_bit_with(
        |config| config.expert_replay_fraction = 0.25,
        "expert_replay",
    );
}

fn resumed_run_continues_bit_for_bit_with(adjust: impl Fn(&mut SacEoConfig), name: &str) {
    let fresh_agent = || fresh_agent_with(&adjust);
    let half = 6 * EPISODE_STEPS as u64;
    let tmp = std::env::temp_dir().join(format!("sac_eo_checkpoint_{name}_{}", std::process::id()));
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
    assert_eq!(expected.len(), 5);
    for ((name, a), (_, b)) in expected.iter().zip(&got) {
        assert!(a == b, "{name} differs after resume");
    }
    // The halfway checkpoint really is an earlier state, so the comparison can fail.
    let weights = |files: &[(String, Vec<u8>)]| {
        files
            .iter()
            .find(|(name, _)| name == "weights.safetensors")
            .unwrap()
            .1
            .clone()
    };
    assert_ne!(weights(&files(&tmp.join("halfway"))), weights(&expected));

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

/// A run that only collected data (learning_starts above its steps) continues from its
/// checkpoint with learning under way; a field that shaped the agent cannot change.
#[test]
fn a_loaded_agent_continues_with_another_learning_start_and_nothing_else() {
    let tmp = std::env::temp_dir().join(format!("sac_eo_continue_{}", std::process::id()));
    let mut collecting = fresh_agent();
    let mut config = collecting.config().clone();
    config.learning_starts = 1_000_000;
    collecting
        .continue_with(config.validated().unwrap())
        .unwrap();
    let mut env = PointMass::new(3);
    sac_eo::env::train(
        &mut collecting,
        &mut env,
        2 * EPISODE_STEPS as u64,
        |_, _| true,
    )
    .unwrap();
    assert_eq!(collecting.counters().updates, 0);
    collecting.save(&tmp, true).unwrap();

    let mut loaded = SacEo::load(&tmp).unwrap();
    let mut changed_beta = loaded.config().clone();
    changed_beta.beta = Some(7.0);
    changed_beta.learning_starts = 100;
    let error = loaded
        .continue_with(changed_beta.validated().unwrap())
        .unwrap_err()
        .to_string();
    assert!(
        error.contains("`beta` = 7.0") && error.contains("built with null"),
        "{error}"
    );
    assert_eq!(
        loaded.config().learning_starts,
        1_000_000,
        "nothing changes on an error"
    );

    let mut learning = loaded.config().clone();
    learning.learning_starts = 100;
    loaded.continue_with(learning.validated().unwrap()).unwrap();
    sac_eo::env::train(&mut loaded, &mut env, EPISODE_STEPS as u64, |_, _| true).unwrap();
    assert_eq!(loaded.counters().updates, EPISODE_STEPS as u64);
    std::fs::remove_dir_all(&tmp).unwrap();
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

/// The byte range of tensor `name`'s data in a safetensors file.
fn tensor_range(bytes: &[u8], name: &str) -> std::ops::Range<usize> {
    let header_len = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let header: serde_json::Value = serde_json::from_slice(&bytes[8..8 + header_len]).unwrap();
    let offsets = &header[name]["data_offsets"];
    let start = 8 + header_len + offsets[0].as_u64().unwrap() as usize;
    let end = 8 + header_len + offsets[1].as_u64().unwrap() as usize;
    start..end
}

/// Writes `bytes` as `dir/file` and records them in `checksums.json`, as a save would have.
fn rewrite_consistently(dir: &std::path::Path, file: &str, bytes: &[u8]) {
    std::fs::write(dir.join(file), bytes).unwrap();
    let path = dir.join("checksums.json");
    let mut sums: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    sums["files"][file] = serde_json::json!({
        "bytes": bytes.len(),
        "crc32": crc32fast::hash(bytes),
    });
    std::fs::write(&path, serde_json::to_vec(&sums).unwrap()).unwrap();
}

#[test]
fn a_changed_byte_or_a_non_finite_tensor_is_refused_naming_file_and_tensor() {
    let tmp = std::env::temp_dir().join(format!("sac_eo_checksums_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    let mut agent = fresh_agent();
    let mut env = PointMass::new(3);
    sac_eo::env::train(&mut agent, &mut env, 2 * EPISODE_STEPS as u64, |_, _| true).unwrap();
    agent.save(&tmp, true).unwrap();
    let sums: serde_json::Value =
        serde_json::from_slice(&std::fs::read(tmp.join("checksums.json")).unwrap()).unwrap();
    let listed: Vec<&String> = sums["files"].as_object().unwrap().keys().collect();
    assert_eq!(
        listed,
        [
            "optimizer.safetensors",
            "replay.safetensors",
            "state.json",
            "weights.safetensors"
        ]
    );
    SacEo::load(&tmp).unwrap();

    // One flipped bit in a weight, in the replay buffer, in state.json: each names its file.
    for (file, at) in [
        ("weights.safetensors", None),
        ("replay.safetensors", None),
        ("state.json", Some(40)),
    ] {
        let original = std::fs::read(tmp.join(file)).unwrap();
        let mut flipped = original.clone();
        let at = at.unwrap_or_else(|| {
            let name = if file == "weights.safetensors" {
                "critic1.w2"
            } else {
                "replay.rewards"
            };
            let range = tensor_range(&original, name);
            range.start + range.len() / 2
        });
        flipped[at] ^= 0x04;
        std::fs::write(tmp.join(file), &flipped).unwrap();
        let err = SacEo::load(&tmp).err().expect("a flipped bit").to_string();
        assert!(
            err.contains(&format!("{file}: corrupt: "))
                && err.contains("CRC-32")
                && err.contains("checksums.json recorded"),
            "{err}"
        );
        std::fs::write(tmp.join(file), &original).unwrap();
    }
    SacEo::load(&tmp).unwrap();

    // A NaN in actor.b1 with matching checksums (a diverged agent's save): refused by name.
    let original = std::fs::read(tmp.join("weights.safetensors")).unwrap();
    let mut poisoned = original.clone();
    let range = tensor_range(&original, "actor.b1");
    poisoned[range.start + 8..range.start + 12].copy_from_slice(&f32::NAN.to_le_bytes());
    rewrite_consistently(&tmp, "weights.safetensors", &poisoned);
    let err = SacEo::load(&tmp).err().expect("a NaN weight").to_string();
    assert!(
        err.contains("weights.safetensors: tensor actor.b1: value 2 of 32 is NaN"),
        "{err}"
    );
    // An infinite Adam moment too.
    rewrite_consistently(&tmp, "weights.safetensors", &original);
    let moments = std::fs::read(tmp.join("optimizer.safetensors")).unwrap();
    let mut poisoned = moments.clone();
    let range = tensor_range(&moments, "model2.adam_v.w1");
    poisoned[range.end - 4..range.end].copy_from_slice(&f32::INFINITY.to_le_bytes());
    rewrite_consistently(&tmp, "optimizer.safetensors", &poisoned);
    let err = SacEo::load(&tmp).err().unwrap().to_string();
    assert!(
        err.contains("optimizer.safetensors: tensor model2.adam_v.w1: value")
            && err.contains("is inf"),
        "{err}"
    );
    rewrite_consistently(&tmp, "optimizer.safetensors", &moments);
    SacEo::load(&tmp).unwrap();

    // A checkpoint of an older build (no checksums.json) loads; its tensors are still checked.
    std::fs::remove_file(tmp.join("checksums.json")).unwrap();
    SacEo::load(&tmp).unwrap();
    let mut poisoned = original.clone();
    let range = tensor_range(&original, "actor.b1");
    poisoned[range.start..range.start + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    std::fs::write(tmp.join("weights.safetensors"), &poisoned).unwrap();
    let err = SacEo::load(&tmp).err().unwrap().to_string();
    assert!(
        err.contains("tensor actor.b1: value 0 of 32 is NaN"),
        "{err}"
    );
    std::fs::remove_dir_all(&tmp).unwrap();
}
