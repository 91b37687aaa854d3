//! Checkpoints: a directory with
//! - `weights.safetensors`: every network (actor, critics and their targets, models, the
//!   partner actor of `Actors::ChosenByReturn`, the reward model of `expert_replay_fraction`),
//!   log alpha (and the partner's) and the expert states D^e;
//! - `optimizer.safetensors`: Adam's first and second moments of every network and of log alpha;
//! - `state.json`: hyperparameters, dimensions, counters, the generator state, Adam step counts,
//!   eps_k, delta_max, the models' normalization and running statistics, D^e_b, the actor
//!   choice;
//! - `replay.safetensors` (optional): the contents of D and D^m;
//! - `checksums.json`, written last: the size and CRC-32 of each file above.
//!
//! With the replay buffers saved, a loaded agent continues bit for bit like the one that was
//! saved. Without them it starts with empty buffers (and so from `learning_starts` again).
//!
//! safetensors and JSON carry no checksum of their own: a flipped byte in a weight would load
//! as another weight. Loading checks every file against `checksums.json` and every tensor for
//! NaN and infinity (the networks, Adam's moments, log alpha, D^e, D and D^m hold finite numbers
//! only), naming the file and tensor at fault; saving refuses a non-finite tensor the same way,
//! so a diverged agent never replaces a good checkpoint. A checkpoint written before checksums
//! existed (no `checksums.json`) loads with a warning, its tensors still checked.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use safetensors::tensor::TensorView;
use safetensors::{Dtype, SafeTensors};
use serde::{Deserialize, Serialize};

use crate::agent::{ActorChoice, Counters};
use crate::buffer::{ReplayBuffer, RunningStats};
use crate::config::SacEoConfig;
use crate::parts::Normalizer;
use crate::{Error, SacEo};
use nn_engine::nn::Mlp;
use nn_engine::rng::Rng;

/// 2: the partner actor and the actor choice.
const FORMAT_VERSION: u32 = 2;
const WEIGHTS: &str = "weights.safetensors";
const OPTIMIZER: &str = "optimizer.safetensors";
const REPLAY: &str = "replay.safetensors";
const STATE: &str = "state.json";
/// The tensors of the partner actor of `Actors::ChosenByReturn`.
const PARTNER: &str = "partner_actor";
const PARTNER_LOG_ALPHA: &str = "partner_log_alpha";
/// The reward model of `expert_replay_fraction` > 0.
const REWARD_MODEL: &str = "reward_model";
const CHECKSUMS: &str = "checksums.json";

/// Size and CRC-32 (IEEE) of one checkpoint file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
struct FileSum {
    bytes: u64,
    crc32: u32,
}

impl FileSum {
    fn of(bytes: &[u8]) -> Self {
        FileSum {
            bytes: bytes.len() as u64,
            crc32: crc32fast::hash(bytes),
        }
    }
}

/// `checksums.json`: every other file of the checkpoint by name.
#[derive(Default, Serialize, Deserialize)]
struct Checksums {
    files: BTreeMap<String, FileSum>,
}

impl Checksums {
    /// Reads `dir/checksums.json`; `None` for a checkpoint written before checksums existed.
    fn load(dir: &Path) -> Result<Option<Self>, Error> {
        let path = dir.join(CHECKSUMS);
        match std::fs::read(&path) {
            Ok(bytes) => serde_json::from_slice(&bytes)
                .map(Some)
                .map_err(|e| checkpoint_error(&path, e.to_string())),
            Err(source) if source.kind() == std::io::ErrorKind::NotFound => {
                tracing::warn!(
                    "checkpoint {}: no {CHECKSUMS} (written before checksums existed): its \
                     files are not checked for corruption, its tensors are checked for NaN/inf",
                    dir.display()
                );
                Ok(None)
            }
            Err(source) => Err(Error::Io { path, source }),
        }
    }

    /// `path`'s bytes as `checksums.json` recorded them, or an error naming both.
    fn verify(&self, path: &Path, bytes: &[u8]) -> Result<(), Error> {
        let name = file_name(path);
        let Some(recorded) = self.files.get(&name) else {
            return Err(checkpoint_error(
                path,
                format!("{CHECKSUMS} has no entry for {name}"),
            ));
        };
        let actual = FileSum::of(bytes);
        if actual != *recorded {
            return Err(checkpoint_error(
                path,
                format!(
                    "corrupt: {} bytes with CRC-32 {:08x}, {CHECKSUMS} recorded {} bytes with \
                     CRC-32 {:08x}",
                    actual.bytes, actual.crc32, recorded.bytes, recorded.crc32
                ),
            ));
        }
        Ok(())
    }
}

fn file_name(path: &Path) -> String {
    path.file_name()
        .map_or_else(String::new, |name| name.to_string_lossy().into_owned())
}

/// Writes `bytes` to `path` and notes its checksum.
fn write_file(path: &Path, bytes: &[u8], sums: &mut Checksums) -> Result<(), Error> {
    std::fs::write(path, bytes).map_err(|source| Error::Io {
        path: path.to_owned(),
        source,
    })?;
    sums.files.insert(file_name(path), FileSum::of(bytes));
    Ok(())
}

/// The first NaN or infinity of tensor `name`, as an error naming it.
fn check_finite(path: &Path, name: &str, values: &[f32]) -> Result<(), Error> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(index) => Err(checkpoint_error(
            path,
            format!(
                "tensor {name}: value {index} of {} is {} (a checkpoint holds finite numbers \
                 only; {} of its values are NaN or infinite)",
                values.len(),
                values[index],
                values.iter().filter(|v| !v.is_finite()).count()
            ),
        )),
    }
}

#[derive(Serialize, Deserialize)]
struct RingState {
    len: usize,
    next: usize,
}

#[derive(Serialize, Deserialize)]
struct CheckpointState {
    format_version: u32,
    obs_dim: usize,
    act_dim: usize,
    config: SacEoConfig,
    counters: Counters,
    rng: Rng,
    adam_steps: BTreeMap<String, u64>,
    eps_k: f32,
    delta_max: f32,
    normalizer: Normalizer,
    model_input_stats: RunningStats,
    model_delta_stats: RunningStats,
    expert_pairs: Vec<usize>,
    expert_trajectory_starts: Vec<usize>,
    expert_batch: Vec<usize>,
    /// Per expert state trust of `Disagreement::Relative` (empty under the paper's rule).
    #[serde(default)]
    expert_trust: Vec<f32>,
    #[serde(default)]
    median_trust: f32,
    /// `Actors::ChosenByReturn`: the partner's eps_k, and the returns that choose the actor.
    #[serde(default)]
    partner_eps: f32,
    #[serde(default)]
    actor_choice: ActorChoice,
    /// Ring positions of D and D^m when `replay.safetensors` was written.
    replay: Option<[RingState; 2]>,
}

/// Tensors to be written, as little-endian bytes.
#[derive(Default)]
struct TensorFile {
    tensors: Vec<(String, Vec<usize>, Vec<u8>)>,
    /// The first tensor added with a NaN or infinity: `write` refuses the file.
    non_finite: Option<(String, usize, usize, f32)>,
}

impl TensorFile {
    fn add(&mut self, name: String, shape: Vec<usize>, values: &[f32]) {
        if self.non_finite.is_none() {
            if let Some(index) = values.iter().position(|v| !v.is_finite()) {
                self.non_finite = Some((name.clone(), index, values.len(), values[index]));
            }
        }
        let bytes = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        self.tensors.push((name, shape, bytes));
    }

    fn add_mlp(&mut self, prefix: &str, values: &Mlp) {
        self.add_flat(prefix, values, &values.params);
    }

    /// `flat` laid out like `net`'s parameters (an Adam moment), named per tensor.
    fn add_flat(&mut self, prefix: &str, net: &Mlp, flat: &[f32]) {
        for (name, shape, range) in net.shape.tensors() {
            self.add(format!("{prefix}.{name}"), shape, &flat[range]);
        }
    }

    fn write(&self, path: &Path, sums: &mut Checksums) -> Result<(), Error> {
        if let Some((name, index, len, value)) = &self.non_finite {
            return Err(checkpoint_error(
                path,
                format!(
                    "not saved: tensor {name}: value {index} of {len} is {value} (the agent \
                     diverged; the previous checkpoint, if any, is kept)"
                ),
            ));
        }
        let views = self
            .tensors
            .iter()
            .map(|(name, shape, bytes)| {
                TensorView::new(Dtype::F32, shape.clone(), bytes)
                    .map(|view| (name.as_str(), view))
                    .map_err(|e| checkpoint_error(path, format!("tensor {name}: {e}")))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let bytes = safetensors::serialize(views, None::<HashMap<String, String>>)
            .map_err(|e| checkpoint_error(path, e.to_string()))?;
        write_file(path, &bytes, sums)
    }
}

fn checkpoint_error(path: &Path, reason: String) -> Error {
    Error::Checkpoint {
        path: path.to_owned(),
        reason,
    }
}

/// Reads `path`, checked against `sums` when the checkpoint has them.
fn read(path: &Path, sums: Option<&Checksums>) -> Result<Vec<u8>, Error> {
    let bytes = std::fs::read(path).map_err(|source| Error::Io {
        path: path.to_owned(),
        source,
    })?;
    if let Some(sums) = sums {
        sums.verify(path, &bytes)?;
    }
    Ok(bytes)
}

/// A loaded safetensors file with checked reads.
struct TensorReader<'a> {
    path: PathBuf,
    file: SafeTensors<'a>,
}

impl<'a> TensorReader<'a> {
    fn new(path: &Path, bytes: &'a [u8]) -> Result<Self, Error> {
        let file =
            SafeTensors::deserialize(bytes).map_err(|e| checkpoint_error(path, e.to_string()))?;
        Ok(TensorReader {
            path: path.to_owned(),
            file,
        })
    }

    /// Reads tensor `name` into `out`, which must have exactly its element count.
    fn read_into(&self, name: &str, out: &mut [f32]) -> Result<(), Error> {
        let tensor = self
            .file
            .tensor(name)
            .map_err(|e| checkpoint_error(&self.path, format!("tensor {name}: {e}")))?;
        if tensor.dtype() != Dtype::F32 || tensor.data().len() != out.len() * 4 {
            return Err(checkpoint_error(
                &self.path,
                format!(
                    "tensor {name}: {:?} {:?}, expected F32 with {} values",
                    tensor.dtype(),
                    tensor.shape(),
                    out.len()
                ),
            ));
        }
        for (o, chunk) in out.iter_mut().zip(tensor.data().chunks_exact(4)) {
            *o = f32::from_le_bytes(chunk.try_into().expect("chunks of 4"));
        }
        check_finite(&self.path, name, out)
    }

    fn read_vec(&self, name: &str) -> Result<Vec<f32>, Error> {
        let len = self
            .file
            .tensor(name)
            .map_err(|e| checkpoint_error(&self.path, format!("tensor {name}: {e}")))?
            .data()
            .len()
            / 4;
        let mut out = vec![0.0; len];
        self.read_into(name, &mut out)?;
        Ok(out)
    }

    fn read_flat(&self, prefix: &str, net_shape: &Mlp, out: &mut [f32]) -> Result<(), Error> {
        for (name, _, range) in net_shape.shape.tensors() {
            self.read_into(&format!("{prefix}.{name}"), &mut out[range])?;
        }
        Ok(())
    }
}

/// Every (name, network, its Adam) of the agent, in a fixed order, the partner actor and the
/// reward model last where the agent has them; `trained_networks!(a)`
/// borrows them shared, `trained_networks!(a, mut)` mutably.
macro_rules! trained_networks {
    ($agent:expr $(, $mutability:tt)?) => {{
        let [c1, c2] = &$($mutability)? $agent.critics;
        let [m1, m2] = &$($mutability)? $agent.models;
        let mut networks = vec![
            ("actor", &$($mutability)? $agent.actor.net, &$($mutability)? $agent.actor.opt),
            ("critic1", &$($mutability)? c1.net, &$($mutability)? c1.opt),
            ("critic2", &$($mutability)? c2.net, &$($mutability)? c2.opt),
            ("model1", &$($mutability)? m1.net, &$($mutability)? m1.opt),
            ("model2", &$($mutability)? m2.net, &$($mutability)? m2.opt),
        ];
        if let Some(partner) = &$($mutability)? $agent.partner {
            networks.push((
                PARTNER,
                &$($mutability)? partner.actor.net,
                &$($mutability)? partner.actor.opt,
            ));
        }
        if let Some(model) = &$($mutability)? $agent.reward_model {
            networks.push((REWARD_MODEL, &$($mutability)? model.fit.net, &$($mutability)? model.fit.opt));
        }
        networks
    }};
}

fn buffer_tensors(file: &mut TensorFile, prefix: &str, b: &ReplayBuffer) {
    let (n, o, a) = (b.len, b.obs_dim, b.act_dim);
    file.add(
        format!("{prefix}.observations"),
        vec![n, o],
        &b.observations[..n * o],
    );
    file.add(format!("{prefix}.actions"), vec![n, a], &b.actions[..n * a]);
    file.add(format!("{prefix}.rewards"), vec![n], &b.rewards[..n]);
    file.add(
        format!("{prefix}.next_observations"),
        vec![n, o],
        &b.next_observations[..n * o],
    );
    file.add(format!("{prefix}.terminals"), vec![n], &b.terminals[..n]);
}

fn read_buffer(
    reader: &TensorReader<'_>,
    prefix: &str,
    ring: &RingState,
    b: &mut ReplayBuffer,
) -> Result<(), Error> {
    if ring.len > b.capacity || ring.next >= b.capacity.max(1) {
        return Err(checkpoint_error(
            &reader.path,
            format!(
                "{prefix}: len {} / next {} do not fit capacity {}",
                ring.len, ring.next, b.capacity
            ),
        ));
    }
    let (n, o, a) = (ring.len, b.obs_dim, b.act_dim);
    reader.read_into(
        &format!("{prefix}.observations"),
        &mut b.observations[..n * o],
    )?;
    reader.read_into(&format!("{prefix}.actions"), &mut b.actions[..n * a])?;
    reader.read_into(&format!("{prefix}.rewards"), &mut b.rewards[..n])?;
    reader.read_into(
        &format!("{prefix}.next_observations"),
        &mut b.next_observations[..n * o],
    )?;
    reader.read_into(&format!("{prefix}.terminals"), &mut b.terminals[..n])?;
    b.len = n;
    b.next = ring.next;
    Ok(())
}

impl SacEo {
    /// Writes a checkpoint into directory `dir` (created if missing); with `with_replay` the
    /// replay buffer D and model buffer D^m too (needed for a bit-for-bit resume).
    pub fn save(&self, dir: &Path, with_replay: bool) -> Result<(), Error> {
        std::fs::create_dir_all(dir).map_err(|source| Error::Io {
            path: dir.to_owned(),
            source,
        })?;
        let mut sums = Checksums::default();
        let mut weights = TensorFile::default();
        let mut optimizer = TensorFile::default();
        let mut adam_steps = BTreeMap::new();
        let obs_dim = self.obs_dim;
        for (name, net, opt) in trained_networks!(self) {
            weights.add_mlp(name, net);
            optimizer.add_flat(&format!("{name}.adam_m"), net, &opt.m);
            optimizer.add_flat(&format!("{name}.adam_v"), net, &opt.v);
            adam_steps.insert(name.to_string(), opt.step);
        }
        for (k, critic) in self.critics.iter().enumerate() {
            weights.add_mlp(&format!("critic{}_target", k + 1), &critic.target);
        }
        weights.add("log_alpha".into(), vec![1], &[self.log_alpha]);
        optimizer.add("log_alpha.adam_m".into(), vec![1], &self.alpha_opt.m);
        optimizer.add("log_alpha.adam_v".into(), vec![1], &self.alpha_opt.v);
        adam_steps.insert("log_alpha".into(), self.alpha_opt.step);
        if let Some(partner) = &self.partner {
            weights.add(PARTNER_LOG_ALPHA.into(), vec![1], &[partner.log_alpha]);
            let opt = &partner.alpha_opt;
            optimizer.add(format!("{PARTNER_LOG_ALPHA}.adam_m"), vec![1], &opt.m);
            optimizer.add(format!("{PARTNER_LOG_ALPHA}.adam_v"), vec![1], &opt.v);
            adam_steps.insert(PARTNER_LOG_ALPHA.into(), opt.step);
        }
        let expert_states = self.expert.state_count(obs_dim);
        weights.add(
            "expert.states".into(),
            vec![expert_states, obs_dim],
            &self.expert.states,
        );
        weights.write(&dir.join(WEIGHTS), &mut sums)?;
        optimizer.write(&dir.join(OPTIMIZER), &mut sums)?;
        let replay = if with_replay {
            let mut file = TensorFile::default();
            buffer_tensors(&mut file, "replay", &self.replay);
            buffer_tensors(&mut file, "model_buffer", &self.model_buffer);
            file.write(&dir.join(REPLAY), &mut sums)?;
            Some([
                RingState {
                    len: self.replay.len,
                    next: self.replay.next,
                },
                RingState {
                    len: self.model_buffer.len,
                    next: self.model_buffer.next,
                },
            ])
        } else {
            None
        };
        let state = CheckpointState {
            format_version: FORMAT_VERSION,
            obs_dim,
            act_dim: self.act_dim,
            config: self.config.clone(),
            counters: self.counters,
            rng: self.rng.clone(),
            adam_steps,
            eps_k: self.eps_k,
            delta_max: self.delta_max,
            normalizer: self.normalizer.clone(),
            model_input_stats: self.model_input_stats.clone(),
            model_delta_stats: self.model_delta_stats.clone(),
            expert_pairs: self.expert.pairs.clone(),
            expert_trajectory_starts: self.expert.trajectory_starts.clone(),
            expert_batch: self.expert_batch.clone(),
            expert_trust: self.expert_trust.clone(),
            median_trust: self.median_trust,
            partner_eps: self.partner.as_ref().map_or(0.0, |partner| partner.eps),
            actor_choice: self.actor_choice.clone(),
            replay,
        };
        let path = dir.join(STATE);
        let json = serde_json::to_string_pretty(&state)
            .map_err(|e| checkpoint_error(&path, e.to_string()))?;
        write_file(&path, json.as_bytes(), &mut sums)?;
        // Last: a checkpoint whose checksums exist was written completely.
        let path = dir.join(CHECKSUMS);
        let json = serde_json::to_string_pretty(&sums)
            .map_err(|e| checkpoint_error(&path, e.to_string()))?;
        std::fs::write(&path, json).map_err(|source| Error::Io { path, source })
    }

    /// Loads a checkpoint written by [`SacEo::save`].
    pub fn load(dir: &Path) -> Result<SacEo, Error> {
        let sums = Checksums::load(dir)?;
        let sums = sums.as_ref();
        let state_path = dir.join(STATE);
        let state: CheckpointState = serde_json::from_slice(&read(&state_path, sums)?)
            .map_err(|e| checkpoint_error(&state_path, e.to_string()))?;
        if state.format_version != FORMAT_VERSION {
            return Err(checkpoint_error(
                &state_path,
                format!(
                    "format_version {} (this build reads {FORMAT_VERSION})",
                    state.format_version
                ),
            ));
        }
        let mut agent = SacEo::new(state.config.clone(), state.obs_dim, state.act_dim)?;
        let weights_path = dir.join(WEIGHTS);
        let weight_bytes = read(&weights_path, sums)?;
        let weights = TensorReader::new(&weights_path, &weight_bytes)?;
        let optimizer_path = dir.join(OPTIMIZER);
        let optimizer_bytes = read(&optimizer_path, sums)?;
        let optimizer = TensorReader::new(&optimizer_path, &optimizer_bytes)?;
        let step =
            |name: &str| {
                state.adam_steps.get(name).copied().ok_or_else(|| {
                    checkpoint_error(&state_path, format!("adam_steps has no `{name}`"))
                })
            };
        for (name, net, opt) in trained_networks!(agent, mut) {
            let shape_only = net.clone();
            weights.read_flat(name, &shape_only, &mut net.params)?;
            optimizer.read_flat(&format!("{name}.adam_m"), &shape_only, &mut opt.m)?;
            optimizer.read_flat(&format!("{name}.adam_v"), &shape_only, &mut opt.v)?;
            opt.step = step(name)?;
        }
        for (k, critic) in agent.critics.iter_mut().enumerate() {
            let shape_only = critic.target.clone();
            weights.read_flat(
                &format!("critic{}_target", k + 1),
                &shape_only,
                &mut critic.target.params,
            )?;
        }
        let mut log_alpha = [0.0];
        weights.read_into("log_alpha", &mut log_alpha)?;
        agent.log_alpha = log_alpha[0];
        optimizer.read_into("log_alpha.adam_m", &mut agent.alpha_opt.m)?;
        optimizer.read_into("log_alpha.adam_v", &mut agent.alpha_opt.v)?;
        agent.alpha_opt.step = step("log_alpha")?;
        if let Some(partner) = &mut agent.partner {
            let mut log_alpha = [0.0];
            weights.read_into(PARTNER_LOG_ALPHA, &mut log_alpha)?;
            partner.log_alpha = log_alpha[0];
            let opt = &mut partner.alpha_opt;
            optimizer.read_into(&format!("{PARTNER_LOG_ALPHA}.adam_m"), &mut opt.m)?;
            optimizer.read_into(&format!("{PARTNER_LOG_ALPHA}.adam_v"), &mut opt.v)?;
            opt.step = step(PARTNER_LOG_ALPHA)?;
            partner.eps = state.partner_eps;
        }
        agent.actor_choice = state.actor_choice;
        agent.expert.states = weights.read_vec("expert.states")?;
        agent.expert.pairs = state.expert_pairs;
        agent.expert.trajectory_starts = state.expert_trajectory_starts;
        let expert_rows = agent.expert.state_count(agent.obs_dim);
        if agent.expert.pairs.iter().any(|&t| t + 1 >= expert_rows)
            || state.expert_batch.len() != agent.expert_batch.len()
        {
            return Err(checkpoint_error(
                &state_path,
                "expert pairs or expert batch do not match expert.states".into(),
            ));
        }
        agent.expert_batch = state.expert_batch;
        if !state.expert_trust.is_empty() && state.expert_trust.len() != expert_rows {
            return Err(checkpoint_error(
                &state_path,
                format!(
                    "expert_trust has {} entries for {expert_rows} expert states",
                    state.expert_trust.len()
                ),
            ));
        }
        agent.expert_trust = state.expert_trust;
        agent.median_trust = state.median_trust;
        if let Some([replay, model_buffer]) = &state.replay {
            let replay_path = dir.join(REPLAY);
            let replay_bytes = read(&replay_path, sums)?;
            let reader = TensorReader::new(&replay_path, &replay_bytes)?;
            read_buffer(&reader, "replay", replay, &mut agent.replay)?;
            read_buffer(
                &reader,
                "model_buffer",
                model_buffer,
                &mut agent.model_buffer,
            )?;
        }
        agent.counters = state.counters;
        agent.rng = state.rng;
        agent.eps_k = state.eps_k;
        agent.delta_max = state.delta_max;
        agent.normalizer = state.normalizer;
        agent.model_input_stats = state.model_input_stats;
        agent.model_delta_stats = state.model_delta_stats;
        Ok(agent)
    }
}
