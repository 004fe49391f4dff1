"""Shared fixtures: paths, and the core package importable without sourcing install/."""

from __future__ import annotations

from pathlib import Path
import sys

ROOT = Path(__file__).resolve().parents[1]
for package in ('swarm_teleop_core', 'world_sim_node', 'swarm_slave_node', 'master_bridge_node',
                'swarm_bringup'):
    path = str(ROOT / 'src' / package)
    if path not in sys.path:
        sys.path.insert(0, path)
