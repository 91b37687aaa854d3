# One state of an expert (any robot or controller), used as an observation-only demonstration.

std_msgs/Header header
uint32 episode
uint32 step
float64[] state
# The last state of the expert's episode.
bool terminal
