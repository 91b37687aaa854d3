# The first observation of an episode, published right after each reset so the learner can act
# first. Later observations arrive as Transition.next_observation.

std_msgs/Header header
uint32 env_id
uint32 episode
float64[] observation
