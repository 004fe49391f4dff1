"""Unit tests: the run configuration never reads a latency an earlier run of this test run
measured (swarm_bringup.latency_cache), so its defaults do not depend on the machine's load."""

from __future__ import annotations

import pytest


@pytest.fixture(autouse=True)
def _own_latency_cache(tmp_path, monkeypatch):
    from swarm_bringup import latency_cache
    monkeypatch.setattr(latency_cache, 'cache_dir', lambda: tmp_path / 'latency_cache')
