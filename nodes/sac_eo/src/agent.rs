//! The agent: owns every network, buffer and counter, and is the public API a node wraps.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::buffer::{Batch, ReplayBuffer, RunningStats, Transition};
use crate::config::{
    Actors, ChoiceIncumbent, ChoiceRule, ExpertWeighting, SacEoConfig, ValidConfig,
};
use crate::parts::{Actor, Critic, ExpertSet, ForwardModel, ModelWork, Normalizer, RewardModel};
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
    /// Actions (rows) `act` returned for evaluation (`deterministic`), and how many of them
    /// were the partner's: under `Actors::ChosenByCritics` the share tells whom the critics
    /// follow.
    #[serde(default)]
    pub evaluation_actions: u64,
    #[serde(default)]
    pub evaluation_partner_actions: u64,
}

impl Counters {
    /// (evaluation actions, of them the partner's).
    pub fn evaluation_actions(&self) -> (u64, u64) {
        (self.evaluation_actions, self.evaluation_partner_actions)
    }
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
    /// `Actors::ChosenByReturn`: the second actor's last policy loss (default under `One`).
    pub partner_actor: ActorLoss,
    /// Which actors act and why (`Actors::ChosenByReturn`; actor 0 alone under `One`).
    pub actor_choice: ActorChoiceReport,
}

/// What [`ActorChoice`] decided at the last trajectory start.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ActorChoiceReport {
    /// The actor evaluated and followed by the soft Bellman targets: 0 the eps_k actor, 1 the
    /// partner at `partner_eps`.
    pub preferred: u8,
    /// The actor of the current trajectory.
    pub acting: u8,
    /// Mean return of each actor's last trajectories (NaN while it has none).
    pub mean_returns: [f64; 2],
}

/// The second actor of `Actors::ChosenByReturn` and `ChosenByCritics`, with its own temperature. It learns while
/// D^e holds expert pairs (without them both actors would be SAC).
pub(crate) struct Partner {
    pub actor: Actor,
    pub log_alpha: f32,
    pub alpha_opt: nn_engine::nn::Adam,
    /// Its eps_k: `partner_eps`, 0 while D^e is empty.
    pub eps: f32,
}

/// Mixed into the seed of the partner actor's initialization ("PARTNER").
const PARTNER_SEED: u64 = 0x5041_5254_4e45_5200;

/// Mixed into the seed of the reward model's initialization ("REWARD").
const REWARD_MODEL_SEED: u64 = 0x5245_5741_5244_0000;

/// Trajectories whose returns an actor is judged by (the newest ones).
pub const RETURN_WINDOW: usize = 3;

/// Which of the two actors of `Actors::ChosenByReturn` acts each trajectory, from the returns
/// of their own trajectories: training returns, sampled actions and all, never evaluation
/// episodes (those measure the result and must not choose it). Deterministic, so a seed gives
/// the same run.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ActorChoice {
    /// Returns of each actor's last trajectories, oldest first (at most [`RETURN_WINDOW`]).
    pub returns: [Vec<f64>; 2],
    /// The actor of the current trajectory.
    pub acting: usize,
    /// Sum of the rewards stored since the current trajectory began.
    pub trajectory_return: f64,
    /// Whether the current trajectory's return counts: it began after the updates began (the
    /// actors act untrained, or uniformly at random, before).
    pub counts: bool,
    /// Trajectories acted by the preferred actor since the other one last acted.
    pub since_other: u32,
}

impl ActorChoice {
    fn mean_return(&self, actor: usize) -> f64 {
        let returns = &self.returns[actor];
        if returns.is_empty() {
            return f64::NAN;
        }
        returns.iter().sum::<f64>() / returns.len() as f64
    }

    /// The squared standard error of an actor's mean return (its returns' sample variance over
    /// their number).
    fn mean_return_variance(&self, actor: usize) -> f64 {
        let returns = &self.returns[actor];
        let mean = self.mean_return(actor);
        let squares: f64 = returns.iter().map(|r| (r - mean).powi(2)).sum();
        squares / (returns.len() * (returns.len() - 1)) as f64
    }

    fn windows_full(&self) -> bool {
        self.returns.iter().all(|r| r.len() == RETURN_WINDOW)
    }

    /// The eps_k actor (0) until both actors have a full window of returns: without evidence,
    /// the policy that imitates the expert is the better guess. Then the incumbent (the eps_k
    /// actor, or the partner, 1), unless the other one's mean return beats the incumbent's by
    /// more than `margin` standard errors of the difference. Why a margin: three returns each
    /// are few, and a lead taken on noise (two near-zero returns on point_mass) leaves the
    /// incumbent one trajectory in four to win it back. In the returns' own units, so it holds
    /// for any reward scale.
    /// With `other_actor_every` 0 the incumbent, always.
    pub fn preferred(&self, rule: ChoiceRule) -> usize {
        let incumbent = match rule.incumbent {
            ChoiceIncumbent::Trust => 0,
            ChoiceIncumbent::Partner => 1,
        };
        if rule.other_actor_every == 0 {
            return incumbent;
        }
        if !self.windows_full() {
            return 0;
        }
        let challenger = 1 - incumbent;
        let lead = self.mean_return(challenger) - self.mean_return(incumbent);
        let standard_error = (self.mean_return_variance(0) + self.mean_return_variance(1)).sqrt();
        if lead > rule.margin * standard_error {
            challenger
        } else {
            incumbent
        }
    }

    /// Closes the current trajectory and picks the actor of the next one: the two in turn (the
    /// eps_k actor first) until each has a full window, then the preferred one, and the other
    /// every `other_actor_every`-th trajectory (with 0, the incumbent from the first one on).
    pub(crate) fn start_trajectory(&mut self, counts: bool, rule: ChoiceRule) {
        if self.counts {
            let returns = &mut self.returns[self.acting];
            returns.push(self.trajectory_return);
            if returns.len() > RETURN_WINDOW {
                returns.remove(0);
            }
        }
        self.trajectory_return = 0.0;
        self.counts = counts;
        self.acting = if !counts {
            0
        } else if rule.other_actor_every == 0 {
            self.preferred(rule)
        } else if !self.windows_full() {
            usize::from(self.returns[1].len() < self.returns[0].len())
        } else if self.since_other + 1 >= rule.other_actor_every {
            self.since_other = 0;
            1 - self.preferred(rule)
        } else {
            self.since_other += 1;
            self.preferred(rule)
        };
    }

    fn report(&self, rule: ChoiceRule) -> ActorChoiceReport {
        ActorChoiceReport {
            preferred: self.preferred(rule) as u8,
            acting: self.acting as u8,
            mean_returns: [self.mean_return(0), self.mean_return(1)],
        }
    }
}

/// Working buffers of [`SacEo::act`], grown to the largest batch of observations seen.
struct ActWorkspace {
    acts: Activations,
    head: SquashedGaussian,
    noise: Vec<f32>,
    /// `Actors::ChosenByCritics`: the partner's actions, the critics' inputs
    /// [observation, action] and activations, and Q_i(s, a) of the eps_k actor's actions (row r
    /// of critic i at i * rows + r) and of the partner's.
    partner_actions: Vec<f32>,
    critic_input: Vec<f32>,
    critic_acts: Activations,
    q_eps_k_actor: Vec<f32>,
    q_partner: Vec<f32>,
    /// Per row, whether the partner's action was taken.
    chosen: Vec<bool>,
}

impl ActWorkspace {
    fn new(agent: &SacEo, rows: usize) -> Self {
        let (o, a) = (agent.obs_dim, agent.act_dim);
        ActWorkspace {
            acts: Activations::new(agent.actor.net.shape, rows),
            head: SquashedGaussian::new(a, rows, agent.actor.head.log_std),
            noise: vec![0.0; rows * a],
            partner_actions: vec![0.0; rows * a],
            critic_input: vec![0.0; rows * (o + a)],
            critic_acts: Activations::new(agent.critics[0].net.shape, rows),
            q_eps_k_actor: vec![0.0; 2 * rows],
            q_partner: vec![0.0; 2 * rows],
            chosen: Vec::with_capacity(rows),
        }
    }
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
    /// Two actors: the second one, and under `Actors::ChosenByReturn` which of the two acts.
    pub(crate) partner: Option<Partner>,
    pub(crate) actor_choice: ActorChoice,
    pub(crate) models: [ForwardModel; 2],
    /// `expert_replay_fraction` > 0: the reward model that labels expert transitions.
    pub(crate) reward_model: Option<RewardModel>,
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
    /// `BellmanTargets::BetterActor`: the eps_k actor's targets, beside the partner's.
    pub(crate) other_bellman_target: Vec<f32>,
    pub(crate) model_training: ModelWork,
    act_workspace: Option<ActWorkspace>,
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
        // Initialized from a generator of its own, so that the agent's stream is the one
        // `Actors::One` draws: without expert data (no partner update, no choice) the two
        // train the same SAC, bit for bit.
        let partner = (config.components().actors.two()
            && config.expert_weighting == ExpertWeighting::Adaptive)
            .then(|| Partner {
                actor: Actor::new(
                    obs_dim,
                    act_dim,
                    h,
                    rows + expert_rows,
                    config.actor_lr,
                    log_std,
                    &mut Rng::seed_from(config.seed ^ PARTNER_SEED),
                ),
                log_alpha: config.initial_alpha.ln(),
                alpha_opt: nn_engine::nn::Adam::new(1, config.alpha_lr),
                eps: 0.0,
            });
        // Its own generator too, so that turning it on changes no other network's start.
        let reward_model = (config.expert_replay_fraction > 0.0).then(|| {
            RewardModel::new(
                obs_dim,
                act_dim,
                h,
                rows,
                config.expert_replay_rows(),
                config.critic_lr,
                &mut Rng::seed_from(config.seed ^ REWARD_MODEL_SEED),
            )
        });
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
            partner,
            actor_choice: ActorChoice::default(),
            models,
            reward_model,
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
            other_bellman_target: vec![0.0; rows],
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

    /// Continues a loaded agent under `config`, which may differ from the one it was built with
    /// only in when learning begins (`learning_starts`, `random_steps`): every other field
    /// shaped its networks, buffers or past updates. Otherwise an error names the first field
    /// that differs, with both values, and nothing changes.
    pub fn continue_with(&mut self, config: ValidConfig) -> Result<(), Error> {
        let config = config.into_inner();
        let schedule_only = SacEoConfig {
            learning_starts: self.config.learning_starts,
            random_steps: self.config.random_steps,
            ..config.clone()
        };
        let (built, asked) = (config_fields(&self.config), config_fields(&schedule_only));
        let changed = asked
            .iter()
            .find(|(field, value)| built.get(*field) != Some(value));
        if let Some((field, value)) = changed {
            return Err(Error::Continue {
                field: field.clone(),
                value: value.to_string(),
                built: built
                    .get(field)
                    .map_or("nothing".to_owned(), |v| v.to_string()),
            });
        }
        self.config = config;
        Ok(())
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
            .is_none_or(|workspace| workspace.head.log_prob.len() < rows);
        if grow {
            self.act_workspace = Some(ActWorkspace::new(self, rows));
        }
        let workspace = self.act_workspace.as_mut().expect("just created");
        let partner = self
            .partner
            .as_ref()
            .filter(|_| !self.expert.pairs.is_empty());
        if let (Some(partner), Actors::ChosenByCritics) = (partner, self.config.components().actors)
        {
            policy_actions(
                &self.actor.net,
                observations,
                deterministic,
                workspace,
                &mut self.rng,
                actions,
            );
            let mut partner_actions = std::mem::take(&mut workspace.partner_actions);
            policy_actions(
                &partner.actor.net,
                observations,
                deterministic,
                workspace,
                &mut self.rng,
                &mut partner_actions[..rows * a],
            );
            critics_choose_partner(
                &self.critics,
                observations,
                actions,
                &partner_actions[..rows * a],
                workspace,
            );
            let mut taken = 0;
            for (row, _) in workspace.chosen.iter().enumerate().filter(|(_, &p)| p) {
                actions[row * a..(row + 1) * a]
                    .copy_from_slice(&partner_actions[row * a..(row + 1) * a]);
                taken += 1;
            }
            if deterministic {
                self.counters.evaluation_partner_actions += taken;
            }
            workspace.partner_actions = partner_actions;
        } else {
            // Evaluation follows the preferred actor, learning the one of the trajectory.
            let actor = if deterministic {
                self.actor_choice.preferred(self.config.choice_rule())
            } else {
                self.actor_choice.acting
            };
            let net = match partner {
                Some(partner) if actor == 1 => &partner.actor.net,
                _ => &self.actor.net,
            };
            policy_actions(
                net,
                observations,
                deterministic,
                workspace,
                &mut self.rng,
                actions,
            );
            if deterministic && partner.is_some() && actor == 1 {
                self.counters.evaluation_partner_actions += rows as u64;
            }
        }
        if deterministic {
            self.counters.evaluation_actions += rows as u64;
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
        self.actor_choice.trajectory_return += f64::from(transition.reward);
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
        if let Some(partner) = &mut self.partner {
            partner.eps = 0.0;
        }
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
            actor_choice: self.actor_choice.report(self.config.choice_rule()),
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

/// The policy `net`'s actions at `observations`: tanh(mean) when `deterministic`, else a sample.
fn policy_actions(
    net: &nn_engine::nn::Mlp,
    observations: &[f32],
    deterministic: bool,
    workspace: &mut ActWorkspace,
    rng: &mut Rng,
    actions: &mut [f32],
) {
    let act_dim = workspace.head.act_dim;
    let rows = actions.len() / act_dim;
    net.forward(observations, workspace.acts.view(rows));
    if deterministic {
        SquashedGaussian::mean_action(workspace.acts.output(rows), act_dim, actions);
    } else {
        rng.fill_normal(&mut workspace.noise[..rows * act_dim]);
        workspace
            .head
            .sample(workspace.acts.output(rows), &workspace.noise, rows);
        actions.copy_from_slice(&workspace.head.action[..rows * act_dim]);
    }
}

/// `Actors::ChosenByCritics`: per row, whether both critics rate the partner's action above the
/// eps_k actor's (Q_i(s, a_partner) > Q_i(s, a_eps_k) for i = 1 and 2), into `workspace.chosen`.
fn critics_choose_partner(
    critics: &[Critic; 2],
    observations: &[f32],
    eps_k_actor_actions: &[f32],
    partner_actions: &[f32],
    workspace: &mut ActWorkspace,
) {
    let act_dim = workspace.head.act_dim;
    let rows = eps_k_actor_actions.len() / act_dim;
    let obs_dim = observations.len() / rows;
    let input = &mut workspace.critic_input[..rows * (obs_dim + act_dim)];
    for (actions, q) in [
        (eps_k_actor_actions, &mut workspace.q_eps_k_actor),
        (partner_actions, &mut workspace.q_partner),
    ] {
        crate::algorithm::concat_rows(observations, obs_dim, actions, act_dim, input);
        for (i, critic) in critics.iter().enumerate() {
            critic.net.forward(input, workspace.critic_acts.view(rows));
            q[i * rows..(i + 1) * rows].copy_from_slice(workspace.critic_acts.output(rows));
        }
    }
    let (q_eps, q_partner) = (&workspace.q_eps_k_actor, &workspace.q_partner);
    workspace.chosen.clear();
    workspace
        .chosen
        .extend((0..rows).map(|r| (0..2).all(|i| q_partner[i * rows + r] > q_eps[i * rows + r])));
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

/// A config's fields by name, as its JSON has them.
fn config_fields(config: &SacEoConfig) -> serde_json::Map<String, serde_json::Value> {
    match serde_json::to_value(config) {
        Ok(serde_json::Value::Object(fields)) => fields,
        _ => unreachable!("SacEoConfig serializes to a JSON object"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The default `choice_margin` and `choice_incumbent`.
    const MARGIN: f64 = 1.0;
    const TRUST: ChoiceIncumbent = ChoiceIncumbent::Trust;

    /// The choice with this margin and incumbent and the default `other_actor_every`.
    fn rule(margin: f64, incumbent: ChoiceIncumbent) -> ChoiceRule {
        ChoiceRule {
            margin,
            incumbent,
            other_actor_every: SacEoConfig::default().other_actor_every,
        }
    }

    /// Runs trajectories with these returns through `choice`, each acted by whom it picked,
    /// and says who acted each.
    fn act(
        choice: &mut ActorChoice,
        returns: impl Fn(usize) -> f64,
        trajectories: usize,
    ) -> Vec<usize> {
        (0..trajectories)
            .map(|_| {
                choice.start_trajectory(true, rule(MARGIN, TRUST));
                choice.trajectory_return = returns(choice.acting);
                choice.acting
            })
            .collect()
    }

    /// The deterministic action of `net` at `observations`, and each critic's Q of it.
    fn mean_actions_and_q(
        net: &nn_engine::nn::Mlp,
        critics: &[Critic; 2],
        observations: &[f32],
        act_dim: usize,
    ) -> (Vec<f32>, [Vec<f32>; 2]) {
        let rows = observations.len() / net.shape.input;
        let mut acts = Activations::new(net.shape, rows);
        net.forward(observations, acts.view(rows));
        let mut actions = vec![0.0; rows * act_dim];
        SquashedGaussian::mean_action(acts.output(rows), act_dim, &mut actions);
        let mut input = vec![0.0; rows * (net.shape.input + act_dim)];
        crate::algorithm::concat_rows(observations, net.shape.input, &actions, act_dim, &mut input);
        let q = [0, 1].map(|i| {
            let mut acts = Activations::new(critics[i].net.shape, rows);
            critics[i].net.forward(&input, acts.view(rows));
            acts.output(rows).to_vec()
        });
        (actions, q)
    }

    #[test]
    fn chosen_by_critics_takes_the_partners_action_where_both_critics_rate_it_higher() {
        let (obs_dim, act_dim, rows) = (3, 2, 64);
        let config = SacEoConfig {
            hidden: 16,
            batch_size: 8,
            expert_batch_size: 4,
            model_batch_size: 8,
            threads: 1,
            actors: Some(Actors::ChosenByCritics),
            ..Default::default()
        };
        let mut agent = SacEo::new(config, obs_dim, act_dim).unwrap();
        let mut rng = Rng::seed_from(7);
        let mut uniform =
            |n: usize| -> Vec<f32> { (0..n).map(|_| (2.0 * rng.uniform() - 1.0) as f32).collect() };
        let observations = uniform(rows * obs_dim);
        let (eps_k_actions, q_eps_k) =
            mean_actions_and_q(&agent.actor.net, &agent.critics, &observations, act_dim);
        let partner_net = agent.partner.as_ref().unwrap().actor.net.clone();
        let (partner_actions, q_partner) =
            mean_actions_and_q(&partner_net, &agent.critics, &observations, act_dim);
        let mut actions = vec![0.0; rows * act_dim];

        // Without expert data the partner does not learn, and the eps_k actor acts everywhere.
        agent.act(&observations, true, &mut actions).unwrap();
        assert_eq!(actions, eps_k_actions);
        assert_eq!(agent.counters.evaluation_actions(), (rows as u64, 0));

        let trajectory: Vec<Vec<f32>> = (0..5).map(|_| uniform(obs_dim)).collect();
        agent.set_expert_trajectories(&[trajectory]).unwrap();
        agent.act(&observations, true, &mut actions).unwrap();
        let mut partner_rows = 0;
        for r in 0..rows {
            let partner = (0..2).all(|i| q_partner[i][r] > q_eps_k[i][r]);
            let expected = if partner {
                &partner_actions
            } else {
                &eps_k_actions
            };
            assert_eq!(
                actions[r * act_dim..(r + 1) * act_dim],
                expected[r * act_dim..(r + 1) * act_dim],
                "row {r}"
            );
            partner_rows += usize::from(partner);
        }
        // Untrained critics rate the two actions at random: both kinds of rows occur.
        assert!(0 < partner_rows && partner_rows < rows, "{partner_rows}");
        assert_eq!(
            agent.counters.evaluation_actions(),
            (2 * rows as u64, partner_rows as u64)
        );
    }

    #[test]
    fn the_actor_that_returns_more_acts_and_the_other_every_fourth_trajectory() {
        let mut choice = ActorChoice::default();
        // Before the updates begin, the eps_k actor acts and nothing is judged.
        choice.start_trajectory(false, rule(MARGIN, TRUST));
        choice.trajectory_return = 1e6;
        assert_eq!(choice.acting, 0);
        let partner_better = |actor: usize| if actor == 1 { 10.0 } else { 1.0 };
        assert_eq!(
            act(&mut choice, partner_better, 12),
            [0, 1, 0, 1, 0, 1, 1, 1, 1, 0, 1, 1],
            "in turn until each has a full window, then the better one, the other one in four"
        );
        assert!(choice.returns[0].iter().all(|&r| r == 1.0), "{choice:?}");
        assert_eq!(choice.preferred(rule(MARGIN, TRUST)), 1);
        // The eps_k actor gets better: found on its next turn, it leads from then on.
        let first_better = |actor: usize| if actor == 0 { 100.0 } else { 10.0 };
        let acted = act(&mut choice, first_better, 8);
        assert_eq!(acted, [1, 0, 0, 0, 0, 1, 0, 0], "{choice:?}");
        assert_eq!(choice.returns[0].len(), RETURN_WINDOW);
    }

    #[test]
    fn the_partner_leads_only_on_full_windows_and_beyond_the_noise() {
        let mut choice = ActorChoice::default();
        assert_eq!(choice.preferred(rule(MARGIN, TRUST)), 0);
        choice.returns = [vec![1.0, 1.0], vec![5.0, 5.0, 5.0]];
        assert_eq!(
            choice.preferred(rule(MARGIN, TRUST)),
            0,
            "the eps_k actor's window is not full"
        );
        choice.returns = [vec![5.0; 3], vec![5.0; 3]];
        assert_eq!(choice.preferred(rule(MARGIN, TRUST)), 0, "a tie");
        choice.returns = [vec![5.0; 3], vec![5.2, 5.3, 5.4]];
        assert_eq!(
            choice.preferred(rule(MARGIN, TRUST)),
            1,
            "0.3 ahead, standard error 0.06"
        );
        // Means 4 and 5, standard error sqrt(3 / 3 + 1 / 3) = 1.15: within the noise.
        choice.returns = [vec![2.0, 4.0, 6.0], vec![4.0, 5.0, 6.0]];
        assert_eq!(choice.preferred(rule(MARGIN, TRUST)), 0);
        choice.returns = [vec![2.0, 4.0, 6.0], vec![6.0, 7.0, 8.0]];
        assert_eq!(
            choice.preferred(rule(MARGIN, TRUST)),
            1,
            "3 ahead, beyond 1.15"
        );
        // In any units: the same returns scaled by 1e-6 choose the same.
        choice.returns = [vec![2e-6, 4e-6, 6e-6], vec![4e-6, 5e-6, 6e-6]];
        assert_eq!(choice.preferred(rule(MARGIN, TRUST)), 0);
    }

    #[test]
    fn the_margin_counts_standard_errors() {
        let mut choice = ActorChoice {
            // Means 4 and 5, standard error 1.15 (above).
            returns: [vec![2.0, 4.0, 6.0], vec![4.0, 5.0, 6.0]],
            ..ActorChoice::default()
        };
        assert_eq!(
            choice.preferred(rule(1.0, TRUST)),
            0,
            "1 ahead, within one standard error"
        );
        assert_eq!(choice.preferred(rule(0.5, TRUST)), 1, "beyond half of one");
        assert_eq!(choice.preferred(rule(0.0, TRUST)), 1, "any lead");
        choice.returns[1] = choice.returns[0].clone();
        assert_eq!(
            choice.preferred(rule(0.0, TRUST)),
            0,
            "a tie goes to the eps_k actor"
        );
    }

    #[test]
    fn a_partner_incumbent_leads_until_the_eps_k_actor_beats_it_beyond_the_noise() {
        let partner = ChoiceIncumbent::Partner;
        let mut choice = ActorChoice::default();
        assert_eq!(choice.preferred(rule(MARGIN, partner)), 0, "no returns yet");
        choice.returns = [vec![4.0, 5.0, 6.0], vec![2.0, 4.0]];
        assert_eq!(
            choice.preferred(rule(MARGIN, partner)),
            0,
            "a window not full yet"
        );
        // The mirror of the cases above: means 4 and 5, standard error 1.15.
        choice.returns = [vec![4.0, 5.0, 6.0], vec![2.0, 4.0, 6.0]];
        assert_eq!(
            choice.preferred(rule(MARGIN, partner)),
            1,
            "within the noise"
        );
        assert_eq!(
            choice.preferred(rule(MARGIN, TRUST)),
            0,
            "the same returns, the other incumbent"
        );
        choice.returns = [vec![6.0, 7.0, 8.0], vec![2.0, 4.0, 6.0]];
        assert_eq!(
            choice.preferred(rule(MARGIN, partner)),
            0,
            "3 ahead, beyond 1.15"
        );
        choice.returns[0] = choice.returns[1].clone();
        assert_eq!(
            choice.preferred(rule(0.0, partner)),
            1,
            "a tie goes to the partner"
        );
    }

    #[test]
    fn with_other_actor_every_zero_the_incumbent_acts_every_trajectory_whatever_the_returns() {
        for (incumbent, actor) in [(TRUST, 0), (ChoiceIncumbent::Partner, 1)] {
            let never = ChoiceRule {
                other_actor_every: 0,
                ..rule(MARGIN, incumbent)
            };
            let mut choice = ActorChoice::default();
            assert_eq!(choice.preferred(never), actor, "before any return");
            let mut acted = Vec::new();
            for _ in 0..12 {
                choice.start_trajectory(true, never);
                // The other actor would lead by far, were it ever judged.
                choice.trajectory_return = if choice.acting == actor { 0.0 } else { 1e6 };
                acted.push(choice.acting);
            }
            assert_eq!(acted, vec![actor; 12]);
            assert_eq!(choice.returns[1 - actor], Vec::<f64>::new());
            assert_eq!(choice.preferred(never), actor);
            // The default turns, for contrast: the other actor acts too.
            let mut choice = ActorChoice::default();
            choice.start_trajectory(true, rule(MARGIN, incumbent));
            choice.start_trajectory(true, rule(MARGIN, incumbent));
            assert_eq!(choice.acting, 1, "the turns before the windows are full");
        }
    }
}
