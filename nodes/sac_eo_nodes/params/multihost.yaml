# A learner that trains from bridges on other hosts (see docs/ros2-host.md, "Several hosts").
# Replace the addresses with this host's own addresses on the networks the bridges are on; each
# bridge runs with `--interface <its address> --peer <this host's address>` and its own
# `--first-env-id` range. Every participant must use the same domain id.
learner:
  ros__parameters:
    domain_id: 0
    # This host's addresses, one per network that leads to a bridge. Only these interfaces are
    # used; 127.0.0.1 may be added to also reach nodes on this host.
    dds_networks: [192.168.1.10]
    sac:
      learning_starts: 5000
