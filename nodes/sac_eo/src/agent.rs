//! The agent: owns every network, buffer and counter, and is the public API a node wraps.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::buffer::{Batch, ReplayBuffer, RunningStats, Transition};
use crate::config::{SacEoConfig, ValidConfig};
use crate::parts::{Actor, Critic, ExpertSet, ForwardModel, ModelWork, Normalizer};
use crate::Error;
use nn_engine::nn::{Activations, Bounded, SquashedGaussian};
use nn_engine::rng::Rng;

/// Parts of the last policy loss L_theta.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ActorLoss {
    /// L_theta = (1 - eps_k) J_pi / j_pi_scale + eps_k (MSE_1 + MSE_2) / 2 (the expert term's
    /// weights under `ExpertPull::Balanced`: 1 - eps_k and eps_k over each term's own pull).
    pub total: f32,
    /// J_pi(theta, D_b) = mean(alpha log pi - min Q).
    pub j_pi: f32,
    /// What J_pi is divided by in L_theta: 1, or mean |min Q| (`PolicyLossScale::MeanAbsQ`).
    pub j_pi_scale: f32,
    /// MSE(phi_i, theta, D^e_b,i), each row's error times its state's trust under
    /// `Disagreement::Relative` (0 when eps_k = 0: the term is not computed).
    pub expert_mse: [f32; 2],
    /// How hard each term pulls on the policy's actions: the sum over the mini-batch of
    /// ||d L_theta / d a|| from (1 - eps_k) J_pi (its -min Q part; the entropy part acts through
    /// log pi) and from the expert term. eps_k alone does not tell their balance; this does.
    pub action_gradient: [f32; 2],
    /// How far the two critics agree on which way J_pi moves the actions: the cosine of
    /// their action gradients over the mini-batch, at least 0 (`CriticTrust::Agreement`; J_pi
    /// is weighted by it). 1 when not measured.
    pub critic_agreement: f32,
    pub log_pi_mean: f32,
    /// Mean of min(Q_1, Q_2) at policy actions.
    pub q_mean: f32,
}

/// Counters of the run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Counters {
    /// Transitions accepted into D.
    pub env_steps: u64,
    /// Updates done (Algorithm 1 lines 12-18).
    pub updates: u64,
    /// Trajectories started (Algorithm 1 line 2).
    pub trajectories: u64,
    /// Transitions rejected at insertion (NaN/inf or wrong length).
    pub rejected_transitions: u64,
}

/// What a learner reports: the last losses, the temperature, eps_k and delta_max, counters.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Diagnostics {
    /// J_Q(psi_i, D_b) of the last update.
    pub critic_loss: [f32; 2],
    pub actor: ActorLoss,
    pub alpha_loss: f32,
    pub alpha: f32,
    pub eps_k: f32,
    /// The paper's delta_max (raw units), whichever rule sets eps_k.
    pub delta_max: f32,
    /// `Disagreement::Relative`: d_ref, the models' median normalized disagreement on their own
    /// data (0 under the paper's rule).
    pub reference_disagreement: f32,
    /// `Disagreement::Relative`: the median over D^e of the same normalized disagreement, at
    /// the policy's actions (0 under the paper's rule). Its ratio to `reference_disagreement`
    /// is how much less the models know about the expert's states than about their own data.
    pub expert_disagreement: f32,
    /// Mean Gaussian NLL of each model over its last training epoch (NaN before any).
    pub model_nll: [f32; 2],
    pub counters: Counters,
    pub replay_len: usize,
    pub model_buffer_len: usize,
    pub expert_states: usize,
    pub expert_pairs: usize,
}

/// SAC-EO. Build with [`SacEo::new`], then per trajectory: [`SacEo::start_trajectory`], and per
/// environment step: [`SacEo::act`], [`SacEo::store_transition`], [`SacEo::update`].
pub struct SacEo {
    pub(crate) config: SacEoConfig,
    pub(crate) obs_dim: usize,
    pub(crate) act_dim: usize,
    pub(crate) actor: Actor,
    pub(crate) critics: [Critic; 2],
    pub(crate) log_alpha: f32,
    pub(crate) alpha_opt: nn_engine::nn::Adam,
    pub(crate) target_entropy: f32,
    pub(crate) models: [ForwardModel; 2],
    pub(crate) log_var: Bounded,
    pub(crate) normalizer: Normalizer,
    pub(crate) model_input_stats: RunningStats,
    pub(crate) model_delta_stats: RunningStats,
    pub(crate) replay: ReplayBuffer,
    pub(crate) model_buffer: ReplayBuffer,
    pub(crate) expert: ExpertSet,
    /// D^e_b: indices of expert pairs, sampled once per trajectory.
    pub(crate) expert_batch: Vec<usize>,
    pub(crate) eps_k: f32,
    pub(crate) delta_max: f32,
    /// `Disagreement::Relative`: each expert state's trust w(s), from the last trajectory start
    /// (empty under the paper's rule), and its mean over the states with a successor.
    pub(crate) expert_trust: Vec<f32>,
    pub(crate) median_trust: f32,
    pub(crate) rng: Rng,
    pub(crate) counters: Counters,
    pub(crate) diagnostics: Diagnostics,
    // Preallocated working buffers of an update.
    pub(crate) batch: Batch,
    pub(crate) critic_input: Vec<f32>,
    pub(crate) bellman_target: Vec<f32>,
    pub(crate) model_training: ModelWork,
    act_workspace: Option<(Activations, SquashedGaussian, Vec<f32>)>,
    pub(crate) pool: Arc<rayon::ThreadPool>,
}

impl SacEo {
    /// Validates `config` ([`SacEoConfig::validated`]) and builds the agent.
    pub fn new(config: SacEoConfig, obs_dim: usize, act_dim: usize) -> Result<Self, Error> {
        Self::with_config(config.validated()?, obs_dim, act_dim)
    }

    /// The agent of a config validated before (a node's parameters, checked once at start).
    pub fn with_config(config: ValidConfig, obs_dim: usize, act_dim: usize) -> Result<Self, Error> {
        if obs_dim == 0 || act_dim == 0 {
            return Err(Error::Config {
                field: "obs_dim/act_dim",
                value: format!("{obs_dim}/{act_dim}"),
                reason: "both dimensions must be at least 1",
            });
        }
        let config = config.into_inner();
        let mut rng = Rng::seed_from(config.seed);
        let h = config.hidden;
        let rows = config.batch_size;
        let expert_rows = config.expert_batch_size;
        let log_std = Bounded::centred(
            config.log_std_min,
            config.log_std_max,
            config.initial_std.ln(),
        );
        let log_var = Bounded::centred(
            config.log_var_min,
            config.log_var_max,
            0.0f32.clamp(config.log_var_min, config.log_var_max),
        );
        let actor = Actor::new(
            obs_dim,
            act_dim,
            h,
            rows + expert_rows,
            config.actor_lr,
            log_std,
            &mut rng,
        );
        let critics = [
            Critic::new(obs_dim, act_dim, h, rows, config.critic_lr, &mut rng),
            Critic::new(obs_dim, act_dim, h, rows, config.critic_lr, &mut rng),
        ];
        let model_rows = config.model_batch_size.max(expert_rows - expert_rows / 2);
        let models = [
            ForwardModel::new(obs_dim, act_dim, h, model_rows, config.model_lr, &mut rng),
            ForwardModel::new(obs_dim, act_dim, h, model_rows, config.model_lr, &mut rng),
        ];
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(config.threads)
            .thread_name(|i| format!("sac-eo-{i}"))
            .build()
            .map_err(|e| Error::ThreadPool(e.to_string()))?;
        // Workers start asynchronously, and a first update can finish on one thread before the
        // other started: wait for all of them here, so that no thread start (with its
        // allocations) falls into a later update.
        pool.broadcast(|_| ());
        Ok(SacEo {
            obs_dim,
            act_dim,
            actor,
            critics,
            log_alpha: config.initial_alpha.ln(),
            alpha_opt: nn_engine::nn::Adam::new(1, config.alpha_lr),
            target_entropy: config.target_entropy.unwrap_or(-(act_dim as f32)),
            models,
            log_var,
            normalizer: Normalizer::identity(obs_dim, act_dim),
            model_input_stats: RunningStats::new(obs_dim + act_dim),
            model_delta_stats: RunningStats::new(obs_dim),
            replay: ReplayBuffer::new(obs_dim, act_dim, config.replay_capacity),
            model_buffer: ReplayBuffer::new(obs_dim, act_dim, config.model_buffer_capacity),
            expert: ExpertSet::default(),
            expert_batch: vec![0; expert_rows],
            eps_k: 0.0,
            delta_max: 0.0,
            expert_trust: Vec::new(),
            median_trust: 0.0,
            rng,
            counters: Counters::default(),
            diagnostics: Diagnostics::default(),
            batch: Batch::new(obs_dim, act_dim, rows),
            critic_input: vec![0.0; rows * (obs_dim + act_dim)],
            bellman_target: vec![0.0; rows],
            model_training: ModelWork::new(
                obs_dim,
                act_dim,
                config.model_batch_size,
                config.model_buffer_capacity,
            ),
            act_workspace: None,
            pool: Arc::new(pool),
            config,
        })
    }

    pub fn config(&self) -> &SacEoConfig {
        &self.config
    }

    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    pub fn act_dim(&self) -> usize {
        self.act_dim
    }

    /// Actions in [-1, 1] for a batch of observations (`rows × obs_dim`, row-major), written
    /// to `actions` (`rows × act_dim`). Stochastic samples of pi_theta, or tanh(mean) when
    /// `deterministic`. While fewer than `config.random_steps` transitions are stored, the
    /// stochastic actions are uniform instead.
    pub fn act(
        &mut self,
        observations: &[f32],
        deterministic: bool,
        actions: &mut [f32],
    ) -> Result<(), Error> {
        let (o, a) = (self.obs_dim, self.act_dim);
        if !observations.len().is_multiple_of(o) || observations.is_empty() {
            return Err(Error::WrongLength {
                what: "act",
                field: "observations",
                expected: o,
                got: observations.len(),
            });
        }
        let rows = observations.len() / o;
        if actions.len() != rows * a {
            return Err(Error::WrongLength {
                what: "act",
                field: "actions",
                expected: rows * a,
                got: actions.len(),
            });
        }
        if let Some((index, &value)) = observations
            .iter()
            .enumerate()
            .find(|(_, v)| !v.is_finite())
        {
            return Err(Error::NonFinite {
                what: "act",
                field: "observations",
                index,
                value,
            });
        }
        if !deterministic && (self.counters.env_steps as usize) < self.config.random_steps {
            for v in actions.iter_mut() {
                *v = (2.0 * self.rng.uniform() - 1.0) as f32;
            }
            return Ok(());
        }
        let grow = self
            .act_workspace
            .as_ref()
            .is_none_or(|(_, head, _)| head.log_prob.len() < rows);
        if grow {
            self.act_workspace = Some((
                Activations::new(self.actor.net.shape, rows),
                SquashedGaussian::new(a, rows, self.actor.head.log_std),
                vec![0.0; rows * a],
            ));
        }
        let (acts, head, noise) = self.act_workspace.as_mut().expect("just created");
        self.actor.net.forward(observations, acts.view(rows));
        if deterministic {
            SquashedGaussian::mean_action(acts.output(rows), a, actions);
        } else {
            self.rng.fill_normal(&mut noise[..rows * a]);
            head.sample(acts.output(rows), noise, rows);
            actions.copy_from_slice(&head.action[..rows * a]);
        }
        Ok(())
    }

    /// Algorithm 1 lines 10-11: stores the transition in D and D^m, or rejects it (NaN/inf or
    /// wrong length), counts and logs the rejection and returns why. A rejected transition
    /// changes nothing else.
    pub fn store_transition(&mut self, transition: &Transition<'_>) -> Result<(), Error> {
        if let Err(e) = transition.validate(self.obs_dim, self.act_dim) {
            self.counters.rejected_transitions += 1;
            let rejected = self.counters.rejected_transitions;
            // Log the first few, then every 1000th, so a flood of bad data cannot flood the log.
            if rejected <= 10 || rejected.is_multiple_of(1000) {
                tracing::warn!(rejected, error = %e, "transition rejected");
            }
            return Err(e);
        }
        self.replay.push(transition);
        self.model_buffer.push(transition);
        self.model_input_stats.add(
            transition
                .observation
                .iter()
                .chain(transition.action)
                .copied(),
        );
        self.model_delta_stats.add(
            transition
                .next_observation
                .iter()
                .zip(transition.observation)
                .map(|(next, now)| next - now),
        );
        self.counters.env_steps += 1;
        Ok(())
    }

    /// Whether D holds enough transitions for [`SacEo::update`] to do anything.
    pub fn ready_to_update(&self) -> bool {
        self.replay.len >= self.config.learning_starts.max(1)
    }

    /// `config.updates_per_step` updates (Algorithm 1 lines 12-18), once D holds at least
    /// `config.learning_starts` transitions. Returns how many updates ran.
    pub fn update(&mut self) -> usize {
        if !self.ready_to_update() {
            return 0;
        }
        let pool = self.pool.clone();
        for _ in 0..self.config.updates_per_step {
            run_with_polling_workers(&pool, || self.update_step());
        }
        self.config.updates_per_step
    }

    /// Replaces D^e with these trajectories. Each is a list of consecutive expert states laid
    /// out like the environment observation; consecutive states form the (s_t, s_t+1) pairs.
    /// D^e is used from the next [`SacEo::start_trajectory`] on; until then the expert term is
    /// off (the current D^e_b belonged to the replaced set).
    pub fn set_expert_trajectories(&mut self, trajectories: &[Vec<Vec<f32>>]) -> Result<(), Error> {
        let mut expert = ExpertSet::default();
        for (k, trajectory) in trajectories.iter().enumerate() {
            append_trajectory(&mut expert, self.obs_dim, k, trajectory)?;
        }
        self.expert = expert;
        self.eps_k = 0.0;
        self.expert_trust.clear();
        Ok(())
    }

    /// Adds one trajectory to D^e (see [`SacEo::set_expert_trajectories`]).
    pub fn add_expert_trajectory(&mut self, states: &[Vec<f32>]) -> Result<(), Error> {
        let k = self.expert.trajectory_starts.len();
        let mut expert = std::mem::take(&mut self.expert);
        let result = append_trajectory(&mut expert, self.obs_dim, k, states);
        self.expert = expert;
        // Until the next trajectory start assesses them, new states count as the average one.
        if !self.expert_trust.is_empty() {
            let count = self.expert.state_count(self.obs_dim);
            self.expert_trust.resize(count, self.median_trust);
        }
        result
    }

    pub fn diagnostics(&self) -> Diagnostics {
        Diagnostics {
            alpha: self.log_alpha.exp(),
            eps_k: self.eps_k,
            delta_max: self.delta_max,
            counters: self.counters,
            replay_len: self.replay.len,
            model_buffer_len: self.model_buffer.len,
            expert_states: self.expert.state_count(self.obs_dim),
            expert_pairs: self.expert.pairs.len(),
            ..self.diagnostics.clone()
        }
    }

    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// Current eps_k (0 in SAC mode or without expert data).
    pub fn eps_k(&self) -> f32 {
        self.eps_k
    }
}

/// Validates a trajectory and appends it to `expert`; on error `expert` is unchanged.
fn append_trajectory(
    expert: &mut ExpertSet,
    obs_dim: usize,
    k: usize,
    states: &[Vec<f32>],
) -> Result<(), Error> {
    if states.len() < 2 {
        return Err(Error::Expert {
            trajectory: k,
            reason: format!(
                "has {} states; at least 2 consecutive states are needed",
                states.len()
            ),
        });
    }
    for (t, state) in states.iter().enumerate() {
        if state.len() != obs_dim {
            return Err(Error::Expert {
                trajectory: k,
                reason: format!(
                    "state {t} has {} values, the observation has {obs_dim}",
                    state.len()
                ),
            });
        }
        if let Some((i, v)) = state.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(Error::Expert {
                trajectory: k,
                reason: format!("state {t} value {i} is {v}: NaN/inf is rejected"),
            });
        }
    }
    let start = expert.state_count(obs_dim);
    expert.trajectory_starts.push(start);
    for state in states {
        expert.states.extend_from_slice(state);
    }
    expert.pairs.extend(start..start + states.len() - 1);
    Ok(())
}

/// Runs `f` on `pool` while every other worker of the pool polls for the jobs that `f`'s
/// `rayon::join`s offer, instead of going to sleep between them. An update makes about ten
/// joins of a millisecond or less each, and a sleeping worker (after a few tens of microseconds
/// without work) takes long to wake on a VM's virtual CPUs; a polling one starts a job at once.
/// Scheduling only: the results are the same bits.
pub(crate) fn run_with_polling_workers<R: Send>(
    pool: &rayon::ThreadPool,
    f: impl FnOnce() -> R + Send,
) -> R {
    let done = AtomicBool::new(false);
    pool.install(|| run_polled(rayon::current_num_threads() - 1, &done, f))
}

/// How long a polling worker goes on without a job.
const MAX_POLLING_IDLE: std::time::Duration = std::time::Duration::from_millis(1);

/// `f`, with `pollers` polling jobs offered to the pool before it starts. Thieves take the
/// oldest job of a deque first, so the pollers are taken before any job `f` offers, and the
/// calling worker never runs one while `f` is unfinished (which would wait for `f` forever).
fn run_polled<R: Send>(pollers: usize, done: &AtomicBool, f: impl FnOnce() -> R + Send) -> R {
    if pollers == 0 {
        let result = f();
        done.store(true, Ordering::Release);
        return result;
    }
    rayon::join(
        || run_polled(pollers - 1, done, f),
        || {
            let mut last_job = std::time::Instant::now();
            while !done.load(Ordering::Acquire) {
                if rayon::yield_now() == Some(rayon::Yield::Executed) {
                    last_job = std::time::Instant::now();
                } else if last_job.elapsed() > MAX_POLLING_IDLE {
                    // No job for long: the machine is likely busy with other processes, which a
                    // polling worker would only take time from; rayon's own idle loop takes over.
                    return;
                } else {
                    std::hint::spin_loop();
                }
            }
        },
    )
    .0
}
