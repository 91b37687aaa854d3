# Every parameter of the SAC-EO learner, set to its default (the paper's Appendix table where the
# paper gives a value). Copy this file and change what you need; a name the learner does not know
# is an error that names it. Use it with
#   ros2 run sac_eo_nodes learner --ros-args --params-file learner.yaml [-p name:=value ...]
# or as the launch file's params_file argument. The run directory's params.yaml holds the
# parameters a run actually used, in this same layout.
#
# The node key follows rcl: `learner` (the default node name), `/ns/learner`, `/**` (any node).
learner:
  ros__parameters:
    # --- DDS -------------------------------------------------------------------------------------
    # DDS domain id 0..232. Left out: ROS_DOMAIN_ID, else 0. Only participants on the same domain
    # see each other.
    # domain_id: 0
    # Local interface addresses DDS may use, for discovery and data. Left out: the environment
    # variable SAC_EO_DDS_NETWORKS (comma-separated), else [127.0.0.1]: nothing leaves this host.
    # To reach bridges on a LAN, list this host's address on that LAN (see params/multihost.yaml).
    # dds_networks: [127.0.0.1]

    # --- Run directory and status ----------------------------------------------------------------
    # Where params.yaml (the resolved parameters), metrics.csv (one row per status), status/ (an
    # MCAP bag of /learner/status) and checkpoint/ go. Left out: runs/learner-<unix time>-<pid>
    # below the working directory. A directory that already has a params.yaml is refused (use
    # `learner --resume DIR` to continue a run).
    # run_dir: runs/my-run
    # /learner/status messages per second; one is also published after every episode.
    status_rate_hz: 2.0
    # Checkpoints (on SIGINT/SIGTERM) include the replay buffers, for an exact resume, or only the
    # networks (false: much smaller).
    checkpoint_with_replay: true
    # Also write a checkpoint at the first episode end after every this many learned steps, so
    # that a killed run resumes from there (`learner --resume DIR`). 0: only when the run stops.
    checkpoint_interval_steps: 50000
    # After every this many learned steps, the next eval_episodes episodes begun run the
    # deterministic policy (tanh of the mean), are not learned from, and their mean return is
    # last_eval_return; each round is a row of evals.csv in the run directory (the phase is
    # "evaluating" while no env learns). A run that reaches max_env_steps finishes the round due
    # then. 0: never.
    eval_interval_steps: 10000
    eval_episodes: 10
    # Stop once this many environment steps were learned from: final status (also printed as one
    # JSON line on stdout), run directory, checkpoint, exit 0. 0: run until SIGINT/SIGTERM.
    max_env_steps: 0

    # --- Expert states (D^e) ---------------------------------------------------------------------
    # From a rosbag2 bag (MCAP or sqlite3, any message types) and a mapping file that selects the
    # state fields: both or neither. Empty strings mean none.
    expert_bag: ""
    expert_mapping: ""
    # Folders of the bag's .msg/.srv definitions where the bag has none (`bag --msg-path`: share
    # trees such as a workspace's install/share, or package folders), searched before
    # AMENT_PREFIX_PATH and the built-in store: a string list, or one ':'-separated string.
    expert_msg_path: []
    # Collect expert trajectories from the live /expert/state topic (sac_eo_msgs/msg/ExpertState,
    # e.g. from `bag_replay`); a state with terminal = true ends a trajectory.
    expert_topic: false
    # Collect expert trajectories live from any topics (a robot driver's sensor_msgs/JointState,
    # /tf, /odom), selected by a mapping file of the expert_mapping format (bags/README.md); the
    # types come from the publishers, their definitions as for expert_bag (expert_msg_path,
    # AMENT_PREFIX_PATH, the built-in store). Sample times are reception times. A trajectory ends
    # where the mapping's [episodes] says (states: this many states; gap_s: a pause; a field or
    # topic), which a live mapping must give. Samples that do not decode or fit the mapping are
    # counted in dropped_expert_states and logged once per topic. Empty string: none.
    expert_live_mapping: ""

    # --- SAC-EO (the sac_eo core's SacEoConfig; every field optional) ----------------------------
    sac:
      # Seed of the one random generator (initialization, sampling, noise).
      seed: 0
      # Discount rate gamma.
      gamma: 0.99
      # Target network exponential moving average tau.
      tau: 0.005
      # Updates per environment step.
      updates_per_step: 1
      # Replay buffer D capacity (transitions).
      replay_capacity: 1000000
      # Model training buffer D^m capacity (transitions).
      model_buffer_capacity: 100000
      # Hidden units of both hidden layers of every network (policy, critics, models).
      hidden: 256
      # Learning rates of the policy, the critics, the temperature alpha (not in the paper:
      # CleanRL's value) and the forward models.
      actor_lr: 0.0001
      critic_lr: 0.0003
      alpha_lr: 0.0003
      model_lr: 0.001
      # Initial temperature alpha.
      initial_alpha: 0.1
      # Entropy target. Left out: -dim(A), the paper's choice.
      # target_entropy: -6.0
      # Policy standard deviation when the network's raw log-std output is 0.
      initial_std: 0.3
      # Bounds of the policy log-std (not in the paper: CleanRL's [-5, 2]).
      log_std_min: -5.0
      log_std_max: 2.0
      # Bounds of the models' log-variance in normalized target units (not in the paper).
      log_var_min: -10.0
      log_var_max: 2.0
      # Mini-batch sizes: from D per update, from D^e once per trajectory (Algorithm 1 line 6),
      # from D^m while training the models.
      batch_size: 1024
      expert_batch_size: 256
      model_batch_size: 256
      # Model training epochs over D^m at the start of each trajectory.
      model_epochs: 10
      # How eps_k is chosen: adaptive (by the rule below), fixed (eps_k = fixed_eps, the
      # paper's ablation) or sac (eps_k = 0: plain SAC, no models are trained).
      expert_weighting: adaptive
      # The rule behind the adaptive eps_k: scale_free (the default, not in the paper: eps_k is
      # the trust of the median expert state, the expert term's share of the pull on the
      # actions, whatever the task's units) or paper (Algorithm 1 exactly: eps_k =
      # 1 / (1 + beta * delta_max), beta 100; with beta 0 modified BCO). The fields after it
      # override one component of the rule each; left out, they are as the rule says
      # (nodes/sac_eo/README.md, "The rule").
      rule: scale_free
      # Scale beta of the adaptive eps_k (the rule's: 0.5 scale-free, 100 paper; the paper tunes
      # 50, 100, 200).
      # beta: 0.5
      # eps_k of expert_weighting: fixed (the paper's ablation: 0.1, 0.01, 0.001).
      fixed_eps: 0.01
      # Exponent p of the scale-free trust 1 / (1 + (beta d / d_ref)^p): 8, a soft threshold at
      # d / d_ref = 1 / beta.
      trust_exponent: 8.0
      # The least eps_k of the scale-free rule: the expert's share of the pull where its states
      # are not trusted (where the learner has not been).
      min_eps: 0.0
      # The models' disagreement: max (the paper's delta_max, raw units) or relative (per
      # expert state, over the models' own-data disagreement d_ref).
      # disagreement: relative
      # The two terms' pulls on the actions: raw (the paper), balanced (eps_k is the expert's
      # share) or at_least (the expert's share at least eps_k).
      # expert_pull: balanced
      # Units of the expert term's state errors: raw (the paper's MSE) or delta_std (each
      # dimension over the models' std of its one-step change).
      # expert_error_units: delta_std
      # The models' mini-batches: shared (the paper) or independent (one shuffle each).
      # model_batches: independent
      # J_pi's weight from its critics: full, or agreement (times the cosine of the two critics'
      # action gradients; measured, not a default).
      # critic_trust: full
      # Expert states in the expert MSE: uniform, or trust (each weighted by its trust).
      # state_weights: uniform
      # Scale of J_pi in the policy loss: raw, or mean_abs_q (J_pi over the batch's mean
      # |min Q|, at least 1, not differentiated: TD3+BC's normalization).
      # policy_loss_scale: mean_abs_q
      # Which actors learn: one (the paper), or chosen_by_return (a second actor at eps_k
      # partner_eps learns beside the first; the one whose last trajectories returned more,
      # beyond the noise of those returns, acts and is evaluated), or chosen_by_critics (the
      # same two; at every state the partner's action is taken where both critics rate it
      # above the first actor's; not the default: measured slower on point_mass).
      # actors: chosen_by_return
      # Whose next actions the critics' targets use with two actors: partner, or better_actor
      # (per transition the higher of the two actors' soft values at s'; not in the paper).
      # bellman_targets: partner
      # eps_k of the second actor of chosen_by_return (not in the paper).
      partner_eps: 0.2
      # With chosen_by_return the partner acts and is evaluated only while its mean return beats
      # the first actor's by more than this many standard errors of the difference.
      choice_margin: 1.0
      # With chosen_by_return the actor preferred until the other one beats it by that margin:
      # trust (the first actor) or partner (measured, not the default: slower on walker-stand).
      choice_incumbent: trust
      # With chosen_by_return one trajectory in this many is acted by the actor not preferred,
      # so that its returns stay current; 0: never (a diagnostic: the incumbent acts and is
      # evaluated throughout, the other one only learns).
      other_actor_every: 4
      # The share of every replay mini-batch that is expert transitions, their actions the
      # first actor's mean at the expert state and their rewards a reward model's fit on the
      # replay buffer (0: off, the default; under measurement).
      expert_replay_fraction: 0.0
      # Environment steps before the first update (not in the paper: the reference
      # implementation collects 5000 steps first).
      learning_starts: 5000
      # Environment steps with uniformly random actions at the start (not in the paper: 0, the
      # policy acts from the first step as in Algorithm 1).
      random_steps: 0
      # Worker threads of one update (not in the paper): the two critics, the two models and the
      # halves of a batch run on separate threads.
      threads: 2
