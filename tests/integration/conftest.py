"""Integration tests need the installed executables (make setup) and a sourced install/."""

from __future__ import annotations

import pytest

from swarm_bringup.processes import executable
from swarm_teleop_core.errors import SwarmTeleopError

from .harness import System


@pytest.fixture
def system(tmp_path):
    try:
        executable('world_sim_node', 'world_sim')
    except SwarmTeleopError as exc:  # a missing build is an error, not a skip
        pytest.fail(str(exc))
    sys_ = System(tmp_path)
    yield sys_
    sys_.close()
