# The learner's answer to the observation with index `step` of episode `episode` of env `env_id`.
# The bridge applies it only if (env_id, episode, step) names the state it is waiting in; any other
# action is stale and is dropped and counted.

std_msgs/Header header
uint32 env_id
uint32 episode
uint32 step
float64[] action
