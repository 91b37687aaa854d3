# One environment step, complete in itself: the learner can store it without any other message.
# Published by the bridge after it applied `action` to env `env_id` in state `observation`.

std_msgs/Header header

# Global id of the environment (bridges on several hosts use disjoint ranges, see EnvSpec).
uint32 env_id
# Episode counter of this env, starting at 0; it increases at every reset.
uint32 episode
# Index of this step within the episode, starting at 0: the action answered observation number `step`.
uint32 step

float64[] observation
# The action the simulator actually applied (after clipping to the bounds, or the fallback action).
float64[] action
float64 reward
float64[] next_observation

# The episode ended in an absorbing state: do not bootstrap from next_observation.
bool terminal
# The episode was cut (time limit, bridge shutdown): next_observation is still a valid state.
bool truncated
# The action did not arrive in time and the bridge applied its fallback action instead.
bool fallback_action
