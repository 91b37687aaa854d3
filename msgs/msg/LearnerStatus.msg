# The learner's progress, published at a fixed rate and after every episode.

std_msgs/Header header

# "waiting_for_spec", "collecting" (initial random steps), "training", "evaluating" or "stopped".
string phase
uint64 env_steps
uint64 updates
uint32 episodes

# NaN until the first episode (or evaluation) has finished.
float64 last_episode_return
float64 last_eval_return

# Expert term: weight eps_k of the current trajectory and the model disagreement behind it.
float64 eps_k
float64 delta_max
float64 alpha
float64 critic_loss
float64 actor_loss
float64 model_loss
# How hard each term of the policy loss pulls on the policy's actions in the last update: the
# sum over the mini-batch of ||d L_theta / d a|| from (1 - eps_k) J_pi (its Q part) and from the
# expert term. Their ratio, not eps_k alone, says which term steers the policy.
float64 j_pi_action_gradient
float64 expert_action_gradient

float64 updates_per_s
float64 env_steps_per_s

uint32 expert_states
# Inputs rejected before they reached a buffer, by reason.
uint64 dropped_wrong_size
uint64 dropped_non_finite
uint64 dropped_unknown_env
uint64 dropped_out_of_order
# Expert states rejected before D^e (wrong state size, NaN/inf), from a bag or /expert/state.
uint64 dropped_expert_states
