"""How slaves are grouped into processes (the launch plan's use of it: test_launch_plan)."""

from __future__ import annotations

import subprocess

from hypothesis import given, strategies as st
import pytest

from swarm_bringup import processes
from swarm_bringup.processes import check_realtime_priority, slave_chunks, \
    slave_process_name, split_evenly
from swarm_slave_node.slave_group import parse_slave_ids
from swarm_teleop_core.errors import SwarmTeleopError


@given(st.integers(1, 200), st.integers(1, 64))
def test_chunks_cover_every_slave_once_with_at_most_k_each(n, k):
    chunks = slave_chunks(n, k)
    ids = [i for first, last in chunks for i in range(first, last + 1)]
    assert ids == list(range(1, n + 1))
    sizes = [last - first + 1 for first, last in chunks]
    assert max(sizes) <= k and max(sizes) - min(sizes) <= 1  # as even as possible
    assert len(chunks) == -(-n // k)


@given(st.integers(1, 200), st.integers(1, 200))
def test_process_names_are_readable(first, size):
    last = first + size - 1
    name = slave_process_name(list(range(first, last + 1)))
    assert name == (f'slave_{first}' if size == 1 else f'slaves_{first}-{last}')


@given(st.lists(st.integers(1, 500), min_size=1, max_size=60, unique=True), st.integers(1, 64))
def test_even_splits_keep_every_id_in_order(ids, k):
    groups = split_evenly(ids, k)
    assert [i for g in groups for i in g] == ids and max(len(g) for g in groups) <= k


def test_slave_ids_accept_lists_and_ranges():
    assert parse_slave_ids('1-3,7') == [1, 2, 3, 7]
    assert parse_slave_ids('4') == [4]
    assert parse_slave_ids('2-3,3-4') == [2, 3, 4]


@pytest.mark.parametrize('text, reason', [
    ('', 'is not an id'), ('a-b', 'is not an id'), ('3-1', 'empty range'),
    ('0-2', '1-based'), ('1,,2', 'is not an id')])
def test_bad_slave_ids_are_refused_with_a_reason(text, reason):
    with pytest.raises(SwarmTeleopError, match=reason):
        parse_slave_ids(text)


@pytest.mark.parametrize('priority, reason', [(-1, 'must be 0'), (100, 'in 1..99')])
def test_rt_priority_out_of_range_is_refused(priority, reason):
    with pytest.raises(SwarmTeleopError, match=reason):
        check_realtime_priority(priority)


def test_rt_priority_not_permitted_is_refused_with_chrts_reason(monkeypatch):
    refused = subprocess.CompletedProcess([], 1, '', "chrt: failed to set pid 0's policy: "
                                          'Operation not permitted')
    monkeypatch.setattr(processes.subprocess, 'run', lambda *a, **k: refused)
    monkeypatch.setattr(processes.shutil, 'which', lambda name: '/usr/bin/chrt')
    with pytest.raises(SwarmTeleopError, match='SCHED_FIFO is not permitted here .*Operation '
                       'not permitted.*ulimit -r'):
        check_realtime_priority(50)
