"""SAC-EO simulation bridge: dm_control environments behind a ROS 2 node, and expert recording."""
