import numpy as np
import pytest

from mind.data.scenario import Polylines


def test_resample_equal_arc_length():
    lines = [np.array([[0.0, 0.0], [10.0, 0.0]]), np.array([[0.0, 0.0], [0.0, 3.0], [4.0, 3.0]])]
    res = Polylines.from_list(lines).resample(5)
    assert res.shape == (2, 5, 2)
    np.testing.assert_allclose(res[0, :, 0], [0, 2.5, 5, 7.5, 10])
    # second line: total length 7, points at 0, 1.75, 3.5, 5.25, 7 along the L
    np.testing.assert_allclose(res[1], [[0, 0], [0, 1.75], [0.5, 3], [2.25, 3], [4, 3]], atol=1e-12)


def test_polylines_round_trip_list():
    lines = [np.random.default_rng(i).normal(size=(n, 2)) for i, n in enumerate([2, 5, 3])]
    pl = Polylines.from_list(lines)
    assert len(pl) == 3
    for a, b in zip(pl.to_list(), lines):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("n", [2, 7])
def test_resample_keeps_endpoints(n):
    line = np.cumsum(np.random.default_rng(n).normal(size=(6, 2)), axis=0)
    res = Polylines.from_list([line]).resample(n)
    np.testing.assert_allclose(res[0, 0], line[0])
    np.testing.assert_allclose(res[0, -1], line[-1])


def test_segments_never_cross_polylines():
    pl = Polylines.from_list([np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]), np.array([[5.0, 5.0], [5.0, 6.0]])])
    seg = pl.segments()
    np.testing.assert_array_equal(seg, [[[0, 0], [1, 0]], [[1, 0], [2, 0]], [[5, 5], [5, 6]]])
    assert Polylines.from_list([]).segments().shape == (0, 2, 2)
