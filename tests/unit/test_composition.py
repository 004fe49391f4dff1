"""How slaves are grouped into processes, and the runner's defaults for it."""

from __future__ import annotations

from hypothesis import given, strategies as st
import pytest

from swarm_bringup.experiment import default_slaves_per_process
from swarm_bringup.processes import slave_chunks, slave_process_name, slaves_in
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
def test_process_names_say_which_slaves_they_run(first, size):
    last = first + size - 1
    name = slave_process_name(list(range(first, last + 1)))
    assert slaves_in(name) == list(range(first, last + 1))
    assert name == (f'slave_{first}' if size == 1 else f'slaves_{first}-{last}')


def test_other_processes_run_no_slave():
    assert slaves_in('world_sim') == slaves_in('master_bridge') == slaves_in('slave_x') == []


def test_the_default_is_one_slave_process_per_core():
    assert default_slaves_per_process(6, 2) == 3
    assert default_slaves_per_process(48, 2) == 24
    assert default_slaves_per_process(5, 2) == 3
    assert default_slaves_per_process(1, 8) == 1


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
