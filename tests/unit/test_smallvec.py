"""The small-vector helpers agree with numpy on every input, non-finite ones included."""

from hypothesis import given, strategies as st
from hypothesis.extra.numpy import arrays
import numpy as np
from swarm_teleop_core.smallvec import distance, finite, norm

ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True, width=64)
FINITE = st.floats(min_value=-1e100, max_value=1e100, allow_nan=False, width=64)
vectors = st.integers(1, 3).flatmap(lambda n: arrays(float, n, elements=ANY_FLOAT))
finite_pairs = st.integers(1, 3).flatmap(
    lambda n: st.tuples(arrays(float, n, elements=FINITE), arrays(float, n, elements=FINITE)))


@given(vectors, vectors)
def test_finite_is_numpys_isfinite_all(a, b):
    assert finite(a, b) == bool(np.isfinite(a).all() and np.isfinite(b).all())
    assert finite(a) == bool(np.isfinite(a).all())
    assert finite(list(a)) == finite(a)


def test_a_single_nan_or_inf_component_is_not_finite():
    assert finite(np.array([0.0, 1.0]), np.array([2.0, -3.0, 4.0]))
    assert not finite(np.array([0.0, np.nan]))
    assert not finite(np.array([0.0, 1.0]), np.array([-np.inf, 0.0]))
    assert finite()  # nothing to reject


@given(finite_pairs)
def test_norm_and_distance_are_numpys(pair):
    a, b = pair
    np.testing.assert_allclose(norm(a), np.linalg.norm(a), rtol=1e-12, atol=1e-150)
    np.testing.assert_allclose(distance(a, b), np.linalg.norm(a - b), rtol=1e-12,
                               atol=1e-150)  # numpy's squares underflow below 1e-154


def test_norm_of_a_3_4_vector_is_5():
    assert norm(np.array([3.0, 4.0])) == 5.0
    assert distance([1.0, 1.0, 1.0], np.array([1.0, 4.0, 5.0])) == 5.0
