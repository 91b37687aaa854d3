# What a bridge simulates. Published latched (reliable, transient local, keep last 1) so a learner
# that starts later still reads it before training.

std_msgs/Header header

# Identifies this bridge process; a new value means the bridge restarted.
string bridge_id
# Task name, e.g. "walker-walk" or "point_mass-easy".
string task
# This bridge owns env ids first_env_id .. first_env_id + num_envs - 1.
uint32 first_env_id
uint32 num_envs

uint32 observation_size
# One name per observation entry, in the flattened order, e.g. "orientations[3]".
string[] observation_names
uint32 action_size
float64[] action_low
float64[] action_high

# Steps per episode before truncation.
uint32 episode_length
# Simulated seconds per environment step.
float64 control_timestep
uint32 seed
