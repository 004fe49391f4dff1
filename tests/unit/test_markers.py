"""/world/markers as a CDR template: field for field the scene ``markers`` builds, for random
scenarios, positions, link lengths, stamps and operator forces (with and without arrow),
filled again and again."""

from __future__ import annotations

from hypothesis import given, settings, strategies as st
import numpy as np
from rclpy.serialization import deserialize_message, serialize_message
from swarm_ros_common import stamp
from swarm_teleop_core.scenario import parse_scenario
from visualization_msgs.msg import MarkerArray
from world_sim_node.messages import markers, MarkerTemplate

from .strategies import tree_scenarios

stamps = st.integers(min_value=0, max_value=2**31 * 1_000_000_000 - 1)


@settings(max_examples=25, deadline=None)
@given(tree_scenarios(max_n=8), st.integers(0, 2**31 - 1),
       st.lists(stamps, min_size=1, max_size=3), st.booleans())
def test_the_template_is_the_scene_markers_builds(raw, seed, times, with_arrow):
    s = parse_scenario(raw, 'random')
    template = MarkerTemplate(s)
    rng = np.random.default_rng(seed)
    for t in times:  # the same template filled again and again
        x = s.positions + rng.normal(scale=s.radius, size=s.positions.shape)
        lengths = s.tree.link_lengths(x)
        force = rng.normal(size=s.dim) * s.f_bar if with_arrow else None
        got = deserialize_message(template.fill(t, x, lengths, force), MarkerArray)
        # (through CDR, where the colours are float32)
        expected = deserialize_message(serialize_message(markers(stamp(t), s, x, lengths,
                                                                 force)), MarkerArray)
        assert got == expected
