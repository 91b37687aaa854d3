//! Every hyperparameter: the paper's Appendix table as the defaults, and the rule that weights
//! the expert term (the scale-free default, or the paper's exactly).

use serde::{Deserialize, Serialize};

/// How eps_k, the weight of the expert state-matching term, is chosen each trajectory.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ExpertWeighting {
    /// eps_k = 1 / (1 + beta * delta_max) (the paper's SAC-EO; beta = 0 is modified BCO).
    Adaptive,
    /// eps_k = `fixed_eps` every trajectory (the paper's ablation).
    Fixed,
    /// eps_k = 0: plain SAC, no models are trained.
    Sac,
}

/// The units of the expert term's state errors ||s_hat - s^e_t+1|| in the policy loss.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ExpertErrorUnits {
    /// Raw state units, as the paper writes the MSE.
    Raw,
    /// Each state dimension divided by the models' standard deviation of its one-step change
    /// (not in the paper). Raw errors are as small as one step's change, which on tasks with
    /// small state changes (cartpole, point mass: ~1e-3) makes the expert term's gradient
    /// ~1e4 times smaller than J_pi's, whatever eps_k says; in these units an error of one
    /// typical step counts 1 on every task.
    DeltaStd,
}

/// Which rule weights the expert term: the paper's, or the scale-free default.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Rule {
    /// Algorithm 1 exactly (the reproduction mode): eps_k = 1 / (1 + beta delta_max) with
    /// delta_max the largest raw-unit disagreement over D^e, both terms in raw units, both
    /// models trained on the same mini-batches; beta 100.
    Paper,
    /// The learner's default (not in the paper): the models trusted state by state in units
    /// that do not depend on the task's, eps_k the expert term's share of the pull on the
    /// policy's actions, and a second actor at a fixed share, the one that returns more acting:
    /// [`Disagreement::Relative`], [`ExpertPull::Balanced`], [`ExpertErrorUnits::DeltaStd`],
    /// [`PolicyLossScale::MeanAbsQ`], [`ModelBatches::Independent`], [`CriticTrust::Full`],
    /// [`Actors::ChosenByReturn`]; beta 0.5 (with `trust_exponent` 8: trusted where the models disagree on an expert state
    /// less than twice as much as on their own data).
    #[default]
    ScaleFree,
}

/// How the models' disagreement on the expert states becomes eps_k.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Disagreement {
    /// The paper: delta_max = max over D^e of ||m_phi1 - m_phi2|| in raw state units, one
    /// eps_k = 1 / (1 + beta delta_max) for every expert state.
    Max,
    /// Per expert state s, d(s) = the RMS over state dimensions of (m_phi1 - m_phi2) / delta_std,
    /// relative to the median of the same on a sample of D^m (the models' own data); the state's
    /// trust is w(s) = 1 / (1 + (beta d(s) / d_ref)^trust_exponent), it weights that state's
    /// error in the MSE, and eps_k is the trust of the median state, w(median of d over D^e).
    /// One outlier state no longer switches the term off for all the others, untrusted states
    /// no longer teach, and the units cancel.
    Relative,
}

/// How eps_k weights the expert term against J_pi.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ExpertPull {
    /// The paper: L_theta = (1 - eps_k) J_pi + eps_k MSE; how hard each term pulls then depends
    /// on the task's state units and Q scale (up to ~1e5 apart between tasks).
    Raw,
    /// Each term is divided by its pull on the actions, the sum over rows of ||d term / d a||
    /// (a constant of the step, not differentiated), then weighted 1 - eps_k and eps_k: eps_k
    /// is the expert term's share of the pull, on every task, and the total pull is 1.
    Balanced,
    /// Both terms in their own units (best with `delta_std` and `mean_abs_q`, where both are
    /// of order one), and the expert term raised, never lowered, to Balanced's pull where it
    /// pulls less: its share of the pull is at least eps_k. Where J_pi knows little (a critic
    /// that has seen no reward has a flat Q, so J_pi over mean |Q| barely pulls) the expert
    /// term leads as in modified BCO; where its own gradient is weak (one step of any action
    /// changes the next state little) eps_k still gives it its share.
    AtLeast,
}

/// Which mini-batches the two forward models are trained on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelBatches {
    /// Both models on the same shuffled mini-batches (they differ by initialization only).
    Shared,
    /// Each model on its own shuffle of D^m, so that their disagreement measures how little the
    /// data pins a prediction down, not only their initializations.
    Independent,
}

/// Which expert states teach in the expert term's MSE.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StateWeights {
    /// Every state of D^e_b counts the same (the paper).
    Uniform,
    /// Each state's error is weighted by its trust w(s) (`Disagreement::Relative`), so states
    /// the models do not know teach less.
    Trust,
}

/// How much of J_pi's weight in L_theta its critics have earned.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CriticTrust {
    /// The paper: J_pi at (1 - eps_k), whatever the critics know.
    Full,
    /// J_pi also times the two critics' agreement on the direction it moves the actions (the
    /// cosine of their action gradients over the mini-batch, at least 0; measured only where
    /// eps_k > 0, so SAC without an expert is unchanged). While neither critic has learned
    /// anything (a sparse reward not found yet, the first updates), J_pi pulls the policy at
    /// its own states where its critics point: at random. Measured: with eps_k ~0.9, that
    /// tenth of the pull undid the expert term on point_mass and cartpole, while eps_k = 0.99
    /// learned as modified BCO does (`docs/experiments/scale-free/rounds.md`).
    Agreement,
}

/// Which actors learn, and which of them acts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Actors {
    /// One actor, trained with eps_k (the paper).
    One,
    /// A second actor (not in the paper) learns beside the first, from the same critics,
    /// buffers, models and D^e_b, with eps_k fixed at `partner_eps`. Each trajectory is acted
    /// by one of the two: the one whose last trajectories returned more, beyond their noise
    /// ([`crate::agent::ActorChoice::preferred`]; the other one every
    /// `other_actor_every`-th trajectory (4), so that its returns stay current),
    /// and that one is evaluated. The critics' soft Bellman targets follow the partner.
    /// Why: the trust rule's eps_k is what point_mass and cartpole need and ruins
    /// walker-stand once the models are trusted, a fixed share of 0.2 is the reverse
    /// (`docs/experiments/scale-free/rounds.md`, round 4), and no signal of the critics or the
    /// models measured so far tells the two cases apart; the returns the two policies make do.
    ChosenByReturn,
    /// The same two actors, chosen state by state instead of trajectory by trajectory (not in
    /// the paper, not the default): at every state, acting and evaluation take the partner's action where both
    /// critics rate it above the eps_k actor's action there, and the eps_k actor's everywhere
    /// else. A greedy step of policy improvement over the pair, as PEX's policy set (Zhang et
    /// al. 2023) chooses between a prior policy and an online one; ties and the critics'
    /// disagreement go to the eps_k actor, so that critics that have learned nothing yet leave
    /// the cloning in charge. It needs no returns, which on walker-stand overlap for most of
    /// the run. Measured (`docs/experiments/scale-free/rounds.md`, round 10): the partner,
    /// trained to maximize both critics, is rated above the eps_k actor at ~90 % of the states
    /// before the critics know anything, which costs point_mass its early cloning.
    ChosenByCritics,
}

impl Actors {
    /// Whether a partner actor learns beside the eps_k actor.
    pub fn two(self) -> bool {
        self != Actors::One
    }
}

/// Under [`Actors::ChosenByReturn`], the actor preferred until the other one's mean return beats
/// its own by more than `choice_margin` standard errors of the difference.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ChoiceIncumbent {
    /// The eps_k actor (the trust rule's).
    #[default]
    Trust,
    /// The partner at `partner_eps`, once both actors have a full window of returns (the
    /// eps_k actor is preferred before that, whatever the incumbent; not the default: measured
    /// slower on walker-stand, `docs/experiments/scale-free/rounds.md` round 11). Why it was
    /// tried: on walker-stand the partner learns faster alone but its returns are noisy enough
    /// that it rarely beats the eps_k actor by the margin, while on point_mass and cartpole the
    /// eps_k actor's lead, once its models are trusted, is many times the margin. Acting 70 %
    /// of walker's trajectories this way, it still learned no faster than under the default.
    Partner,
}

/// The settings [`crate::agent::ActorChoice`] decides by (`choice_margin`, `choice_incumbent`,
/// `other_actor_every` of the config).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChoiceRule {
    pub margin: f64,
    pub incumbent: ChoiceIncumbent,
    /// One trajectory in this many is acted by the actor that is not preferred; 0: never, the
    /// incumbent acts and is evaluated throughout while the other one only learns.
    pub other_actor_every: u32,
}

/// Whose next actions the critics' soft Bellman targets use under [`Actors::ChosenByReturn`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BellmanTargets {
    /// The partner's, whichever actor acts.
    Partner,
    /// Per transition, the higher of the two actors' soft values at s' (not in the paper): the
    /// value of the policy that follows, at each state, whichever actor the critics rate higher
    /// there, which is at least either actor's. Costs a second target pass per update.
    BetterActor,
}

/// The components a [`Rule`] stands for, after the explicit overrides of a config.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Components {
    pub beta: f32,
    pub disagreement: Disagreement,
    pub expert_pull: ExpertPull,
    pub expert_error_units: ExpertErrorUnits,
    pub policy_loss_scale: PolicyLossScale,
    pub model_batches: ModelBatches,
    pub critic_trust: CriticTrust,
    pub state_weights: StateWeights,
    pub actors: Actors,
    pub bellman_targets: BellmanTargets,
}

impl Rule {
    fn components(self) -> Components {
        match self {
            Rule::Paper => Components {
                beta: 100.0,
                disagreement: Disagreement::Max,
                expert_pull: ExpertPull::Raw,
                expert_error_units: ExpertErrorUnits::Raw,
                policy_loss_scale: PolicyLossScale::Raw,
                model_batches: ModelBatches::Shared,
                critic_trust: CriticTrust::Full,
                state_weights: StateWeights::Uniform,
                actors: Actors::One,
                bellman_targets: BellmanTargets::Partner,
            },
            Rule::ScaleFree => Components {
                beta: 0.5,
                disagreement: Disagreement::Relative,
                expert_pull: ExpertPull::Balanced,
                expert_error_units: ExpertErrorUnits::DeltaStd,
                policy_loss_scale: PolicyLossScale::MeanAbsQ,
                model_batches: ModelBatches::Independent,
                critic_trust: CriticTrust::Full,
                state_weights: StateWeights::Uniform,
                actors: Actors::ChosenByReturn,
                bellman_targets: BellmanTargets::Partner,
            },
        }
    }
}

/// The scale of J_pi(theta, D_b) in the policy loss L_theta.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PolicyLossScale {
    /// J_pi as the paper writes it.
    Raw,
    /// J_pi divided by the mini-batch's mean |min_i Q_psi_i(s, a)|, a constant of the step
    /// (not in the paper; TD3+BC's normalization). J_pi's gradient grows with the returns
    /// (|Q| ~ 1e2 here) while the expert term's does not: so scaled, and with the expert term in
    /// `delta_std` units, both terms are of order one and eps_k weights them as it says.
    MeanAbsQ,
}

/// Hyperparameters. Defaults are the paper's (Appendix table) where the paper gives a value;
/// the others are marked "not in the paper" with where the default comes from. Every field is
/// optional in JSON (`#[serde(default)]`), so a config file overrides only what it names.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SacEoConfig {
    /// Seed of the one random generator (initialization, sampling, noise).
    pub seed: u64,
    /// Discount rate gamma.
    pub gamma: f32,
    /// Target network exponential moving average tau.
    pub tau: f32,
    /// Updates per environment step.
    pub updates_per_step: usize,
    /// Replay buffer D capacity.
    pub replay_capacity: usize,
    /// Model training buffer D^m capacity.
    pub model_buffer_capacity: usize,
    /// Hidden units of both hidden layers of every network (policy, critics, models).
    pub hidden: usize,
    /// Policy learning rate.
    pub actor_lr: f32,
    /// Critic learning rate.
    pub critic_lr: f32,
    /// Temperature learning rate (not in the paper: CleanRL's 3e-4 for the critics and alpha).
    pub alpha_lr: f32,
    /// Model learning rate.
    pub model_lr: f32,
    /// Initial temperature alpha.
    pub initial_alpha: f32,
    /// Entropy target; `None` means -dim(A), the paper's choice.
    pub target_entropy: Option<f32>,
    /// Policy standard deviation when the network's raw log-std output is 0.
    pub initial_std: f32,
    /// Bounds of the policy log-std (not in the paper: CleanRL's [-5, 2]).
    pub log_std_min: f32,
    pub log_std_max: f32,
    /// Bounds of the models' log-variance in normalized target units (not in the paper).
    pub log_var_min: f32,
    pub log_var_max: f32,
    /// Mini-batch size sampled from D.
    pub batch_size: usize,
    /// Mini-batch size sampled from D^e (once per trajectory, Algorithm 1 line 6).
    pub expert_batch_size: usize,
    /// Mini-batch size sampled from D^m while training the models.
    pub model_batch_size: usize,
    /// Model training epochs over D^m at the start of each trajectory.
    pub model_epochs: usize,
    /// How eps_k is chosen.
    pub expert_weighting: ExpertWeighting,
    /// The rule behind the adaptive eps_k; `beta`, the four fields after `fixed_eps` and
    /// `policy_loss_scale` override one of
    /// its components each (`None`: as the rule says).
    pub rule: Rule,
    /// Scale parameter beta of the adaptive eps_k (`None`: the rule's, 100 for the paper, which
    /// tunes 50, 100, 200, and 0.5 for the scale-free rule).
    pub beta: Option<f32>,
    /// eps_k of `ExpertWeighting::Fixed` (the paper's ablation: 0.1, 0.01, 0.001).
    pub fixed_eps: f32,
    /// The exponent p of `Disagreement::Relative`'s trust 1 / (1 + (beta d / d_ref)^p), not in
    /// the paper: 1 is the paper's shape; the default, 8, makes it a soft threshold at
    /// d / d_ref = 1 / beta (trusted below, not above), because a share of the pull of a tenth
    /// for an uninformed J_pi undoes the expert term where the models are right (point_mass,
    /// cartpole), while a BCO-like share misleads where they are not (walker).
    pub trust_exponent: f32,
    /// The smallest eps_k of `Disagreement::Relative` (not in the paper): the expert's share
    /// of the pull where the models are not trusted at the expert's states, which is where the
    /// learner has never been, so where it would need the expert most.
    pub min_eps: f32,
    pub disagreement: Option<Disagreement>,
    pub expert_pull: Option<ExpertPull>,
    /// Units of the expert term's MSE in L_theta.
    pub expert_error_units: Option<ExpertErrorUnits>,
    pub model_batches: Option<ModelBatches>,
    pub critic_trust: Option<CriticTrust>,
    pub state_weights: Option<StateWeights>,
    /// Scale of J_pi in L_theta.
    pub policy_loss_scale: Option<PolicyLossScale>,
    pub actors: Option<Actors>,
    pub bellman_targets: Option<BellmanTargets>,
    /// eps_k of the second actor of `Actors::ChosenByReturn` (not in the paper; 0.2 is the
    /// fixed share that learned walker-stand fastest, round 4).
    pub partner_eps: f32,
    /// `Actors::ChosenByReturn`: the partner is preferred only while its mean return beats the
    /// eps_k actor's by more than this many standard errors of the difference (not in the
    /// paper; [`crate::agent::ActorChoice::preferred`]).
    pub choice_margin: f64,
    /// `Actors::ChosenByReturn`: the actor preferred until the other one beats it by the margin.
    pub choice_incumbent: ChoiceIncumbent,
    /// `Actors::ChosenByReturn`: one trajectory in this many is acted by the actor that is not
    /// preferred, so that its returns stay current (not in the paper); 0: never, the incumbent
    /// acts and is evaluated from the first judged trajectory on while the other one only
    /// learns (a diagnostic: what the other actor's trajectories do to the one that acts).
    pub other_actor_every: u32,
    /// The share of each mini-batch D_b that is expert transitions instead of D's (not in the
    /// paper; 0, off, is the default): pairs (s^e_t, a_hat, r_hat, s^e_t+1) of D^e, a_hat the
    /// eps_k actor's mean action at s^e_t (the action the models say reaches s^e_t+1, as far as
    /// that actor has learned it) and r_hat a reward model's fit on D at (s^e_t+1, a_hat). The
    /// critics learn the expert states' values and both actors' J_pi runs on those states too,
    /// as RLPD mixes demonstrations with actions into every batch. Under measurement in
    /// `docs/experiments/scale-free/rounds.md`.
    pub expert_replay_fraction: f32,
    /// Environment steps before the first update (not in the paper: the reference
    /// implementation collects 5000 steps first).
    pub learning_starts: usize,
    /// Environment steps with uniformly random actions at the start (not in the paper: 0, the
    /// policy acts from the first step as in Algorithm 1).
    pub random_steps: usize,
    /// Worker threads of one update (not in the paper). The two critics, the two models and the
    /// halves of a batch run on separate threads.
    pub threads: usize,
}

impl Default for SacEoConfig {
    fn default() -> Self {
        SacEoConfig {
            seed: 0,
            gamma: 0.99,
            tau: 5e-3,
            updates_per_step: 1,
            replay_capacity: 1_000_000,
            model_buffer_capacity: 100_000,
            hidden: 256,
            actor_lr: 1e-4,
            critic_lr: 3e-4,
            alpha_lr: 3e-4,
            model_lr: 1e-3,
            initial_alpha: 0.1,
            target_entropy: None,
            initial_std: 0.3,
            log_std_min: -5.0,
            log_std_max: 2.0,
            log_var_min: -10.0,
            log_var_max: 2.0,
            batch_size: 1024,
            expert_batch_size: 256,
            model_batch_size: 256,
            model_epochs: 10,
            expert_weighting: ExpertWeighting::Adaptive,
            rule: Rule::ScaleFree,
            beta: None,
            fixed_eps: 0.01,
            trust_exponent: 8.0,
            min_eps: 0.0,
            disagreement: None,
            expert_pull: None,
            expert_error_units: None,
            model_batches: None,
            critic_trust: None,
            state_weights: None,
            policy_loss_scale: None,
            actors: None,
            bellman_targets: None,
            partner_eps: 0.2,
            choice_margin: 1.0,
            choice_incumbent: ChoiceIncumbent::Trust,
            other_actor_every: 4,
            expert_replay_fraction: 0.0,
            learning_starts: 5000,
            random_steps: 0,
            threads: 2,
        }
    }
}

/// A configuration that passed [`SacEoConfig::validate`]: [`crate::SacEo::with_config`] builds
/// an agent from it without checking it again. Reads as the config it holds.
#[derive(Clone, Debug, PartialEq)]
pub struct ValidConfig(SacEoConfig);

impl ValidConfig {
    pub fn into_inner(self) -> SacEoConfig {
        self.0
    }
}

impl std::ops::Deref for ValidConfig {
    type Target = SacEoConfig;
    fn deref(&self) -> &SacEoConfig {
        &self.0
    }
}

impl SacEoConfig {
    /// The config once [`SacEoConfig::validate`] accepts it; the error names the field.
    pub fn validated(self) -> Result<ValidConfig, crate::Error> {
        self.validate()?;
        Ok(ValidConfig(self))
    }

    /// Rows of each D_b that are expert transitions (`expert_replay_fraction` of the batch).
    pub fn expert_replay_rows(&self) -> usize {
        (self.expert_replay_fraction * self.batch_size as f32).round() as usize
    }

    /// How `Actors::ChosenByReturn` chooses the acting actor.
    pub fn choice_rule(&self) -> ChoiceRule {
        ChoiceRule {
            margin: self.choice_margin,
            incumbent: self.choice_incumbent,
            other_actor_every: self.other_actor_every,
        }
    }

    /// The rule's components with this config's overrides.
    pub fn components(&self) -> Components {
        let rule = self.rule.components();
        Components {
            beta: self.beta.unwrap_or(rule.beta),
            disagreement: self.disagreement.unwrap_or(rule.disagreement),
            expert_pull: self.expert_pull.unwrap_or(rule.expert_pull),
            expert_error_units: self.expert_error_units.unwrap_or(rule.expert_error_units),
            policy_loss_scale: self.policy_loss_scale.unwrap_or(rule.policy_loss_scale),
            model_batches: self.model_batches.unwrap_or(rule.model_batches),
            critic_trust: self.critic_trust.unwrap_or(rule.critic_trust),
            state_weights: self.state_weights.unwrap_or(rule.state_weights),
            actors: self.actors.unwrap_or(rule.actors),
            bellman_targets: self.bellman_targets.unwrap_or(rule.bellman_targets),
        }
    }

    /// Checks values that would make the algorithm meaningless, naming the field.
    pub fn validate(&self) -> Result<(), crate::Error> {
        let bad = |field: &'static str, value: String, reason: &'static str| {
            Err(crate::Error::Config {
                field,
                value,
                reason,
            })
        };
        if !(0.0..=1.0).contains(&self.gamma) {
            return bad("gamma", self.gamma.to_string(), "must lie in [0, 1]");
        }
        if !(0.0..=1.0).contains(&self.tau) {
            return bad("tau", self.tau.to_string(), "must lie in [0, 1]");
        }
        for (field, value) in [
            ("replay_capacity", self.replay_capacity),
            ("model_buffer_capacity", self.model_buffer_capacity),
            ("hidden", self.hidden),
            ("batch_size", self.batch_size),
            ("model_batch_size", self.model_batch_size),
            ("threads", self.threads),
        ] {
            if value == 0 {
                return bad(field, "0".into(), "must be at least 1");
            }
        }
        if self.expert_batch_size < 2 {
            return bad(
                "expert_batch_size",
                self.expert_batch_size.to_string(),
                "must be at least 2 (it is split in two halves, one per model)",
            );
        }
        if self.initial_alpha <= 0.0 {
            return bad(
                "initial_alpha",
                self.initial_alpha.to_string(),
                "must be positive",
            );
        }
        if self.log_std_min.partial_cmp(&self.log_std_max) != Some(std::cmp::Ordering::Less) {
            return bad(
                "log_std_min",
                self.log_std_min.to_string(),
                "must be below log_std_max",
            );
        }
        if self.log_var_min.partial_cmp(&self.log_var_max) != Some(std::cmp::Ordering::Less) {
            return bad(
                "log_var_min",
                self.log_var_min.to_string(),
                "must be below log_var_max",
            );
        }
        let ln_std = self.initial_std.ln();
        if !(ln_std > self.log_std_min && ln_std < self.log_std_max) {
            return bad(
                "initial_std",
                self.initial_std.to_string(),
                "its log must lie strictly inside [log_std_min, log_std_max]",
            );
        }
        let beta = self.components().beta;
        if !(beta >= 0.0 && beta.is_finite()) {
            return bad("beta", beta.to_string(), "must be finite and >= 0");
        }
        if !(self.trust_exponent > 0.0 && self.trust_exponent.is_finite()) {
            return bad(
                "trust_exponent",
                self.trust_exponent.to_string(),
                "must be finite and > 0",
            );
        }
        if !(0.0..=1.0).contains(&self.min_eps) {
            return bad("min_eps", self.min_eps.to_string(), "must be in [0, 1]");
        }
        if !(0.0..=1.0).contains(&self.partner_eps) {
            return bad(
                "partner_eps",
                self.partner_eps.to_string(),
                "must lie in [0, 1]",
            );
        }
        if !(self.choice_margin.is_finite() && self.choice_margin >= 0.0) {
            return bad(
                "choice_margin",
                self.choice_margin.to_string(),
                "must be finite and >= 0",
            );
        }
        if !(0.0..1.0).contains(&self.expert_replay_fraction) {
            return bad(
                "expert_replay_fraction",
                self.expert_replay_fraction.to_string(),
                "must lie in [0, 1): D_b keeps at least one transition of D",
            );
        }
        let expert_rows = self.expert_replay_rows();
        if self.expert_replay_fraction > 0.0 && !(1..self.batch_size).contains(&expert_rows) {
            return bad(
                "expert_replay_fraction",
                format!(
                    "{} (of batch_size {})",
                    self.expert_replay_fraction, self.batch_size
                ),
                "must give at least one row of the mini-batch and leave one, or be 0 for off",
            );
        }
        if !(0.0..=1.0).contains(&self.fixed_eps) {
            return bad(
                "fixed_eps",
                self.fixed_eps.to_string(),
                "must lie in [0, 1]",
            );
        }
        Ok(())
    }
}
