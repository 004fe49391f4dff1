"""The swarm safety layer's node (the rules are swarm_teleop_core.safety)."""
