"""Tests of the native DTW bindings: values against dtaidistance, Algorithm 2 against a
pure-NumPy re-implementation written here."""

from __future__ import annotations

import numpy as np
import pytest

from arcade import _native

RTOL = 1e-12


def random_walk(rng: np.random.Generator, n: int, dims: int) -> np.ndarray:
    """A random walk of n points in `dims` dimensions (uniform steps in [-1, 1))."""
    return np.cumsum(rng.uniform(-1.0, 1.0, size=(n, dims)), axis=0)


def ref_dtw(a: np.ndarray, b: np.ndarray) -> float:
    """Textbook DTW: squared Euclidean local cost, three neighbours, sqrt of the total."""
    cost = ((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=-1)
    n, m = cost.shape
    acc = np.full((n + 1, m + 1), np.inf)
    acc[0, 0] = 0.0
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            acc[i, j] = cost[i - 1, j - 1] + min(acc[i - 1, j], acc[i, j - 1], acc[i - 1, j - 1])
    return float(np.sqrt(acc[n, m]))


def ref_algorithm_2(
    accepted: list[np.ndarray], candidates: list[np.ndarray], beta: float, left_out: np.ndarray
) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
    """Algorithm 2 with the given left-out indices: (S, T, delta, accepted flags)."""
    h = len(accepted)
    pair = np.zeros((h, h))
    for i in range(h):
        for j in range(i + 1, h):
            pair[i, j] = pair[j, i] = ref_dtw(accepted[i], accepted[j])
    s = pair.sum(axis=1)
    threshold = beta * s.min()
    delta = np.array(
        [
            sum(ref_dtw(c, accepted[i]) for i in range(h) if i != l)
            for c, l in zip(candidates, left_out)
        ]
    )
    return s, threshold, delta, delta <= threshold


# ---- dtw_distance ----


def test_distance_hand_computed() -> None:
    # [0,1,2] vs [0,2]: local costs rows (0,4), (1,1), (4,0) -> accumulated 1 -> distance 1.
    a = np.array([[0.0], [1.0], [2.0]])
    b = np.array([[0.0], [2.0]])
    assert _native.dtw_distance(a, b) == 1.0
    assert _native.dtw_distance(b, a) == 1.0
    assert _native.dtw_distance(np.array([[0.0, 0.0]]), np.array([[3.0, 4.0]])) == 5.0


def test_distance_matches_dtaidistance() -> None:
    dtw_ndim = pytest.importorskip("dtaidistance.dtw_ndim")
    rng = np.random.default_rng(1)
    for case in range(80):
        dims = 1 + case % 8
        a = random_walk(rng, int(rng.integers(1, 60)), dims)
        b = random_walk(rng, int(rng.integers(1, 60)), dims)
        want = dtw_ndim.distance(a, b)
        got = _native.dtw_distance(a, b)
        assert got == pytest.approx(want, rel=RTOL, abs=1e-300), (case, a.shape, b.shape)


def test_distance_matches_reference_and_is_symmetric() -> None:
    rng = np.random.default_rng(2)
    for case in range(30):
        dims = 1 + case % 4
        a = random_walk(rng, int(rng.integers(1, 25)), dims)
        b = random_walk(rng, int(rng.integers(1, 25)), dims)
        d = _native.dtw_distance(a, b)
        assert d == pytest.approx(ref_dtw(a, b), rel=RTOL)
        assert d == _native.dtw_distance(b, a)
        assert _native.dtw_distance(a, a) == 0.0


def test_distance_accepts_non_contiguous_arrays() -> None:
    rng = np.random.default_rng(3)
    a = random_walk(rng, 20, 6)
    b = random_walk(rng, 15, 6)
    a_f = np.asfortranarray(a)
    b_strided = np.repeat(b, 2, axis=1)[:, ::2]
    assert not b_strided.flags.c_contiguous
    assert _native.dtw_distance(a_f, b_strided) == _native.dtw_distance(a, b)


def test_distance_band() -> None:
    rng = np.random.default_rng(4)
    a = random_walk(rng, 30, 3)
    b = random_walk(rng, 30, 3)
    full = _native.dtw_distance(a, b)
    assert _native.dtw_distance(a, b, band=None) == full
    assert _native.dtw_distance(a, b, band=30) == full
    # Band 0 on equal lengths is the Euclidean distance of the stacked points.
    assert _native.dtw_distance(a, b, band=0) == pytest.approx(np.linalg.norm(a - b), rel=RTOL)
    assert _native.dtw_distance(a, b, band=3) >= full


def test_distance_errors() -> None:
    with pytest.raises(_native.ArcadeError):
        _native.dtw_distance(np.zeros((3, 2)), np.zeros((3, 1)))
    with pytest.raises(_native.ArcadeError):
        _native.dtw_distance(np.zeros((0, 2)), np.zeros((3, 2)))
    with pytest.raises(_native.ArcadeError):
        _native.dtw_distance(np.array([[0.0], [np.nan]]), np.zeros((3, 1)))
    with pytest.raises(_native.ArcadeError):
        _native.dtw_distance(np.zeros((3, 0)), np.zeros((3, 0)))
    with pytest.raises(TypeError):
        _native.dtw_distance(np.zeros(3), np.zeros(3))  # not 2-D


# ---- dtw_validate ----


def near_threshold_data(
    seed: int, h: int, count: int, dims: int
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Accepted demos around a common path; candidates mixing demo 0 with noise at weights
    spread so that some land below and some above the threshold. Lengths differ."""
    rng = np.random.default_rng(seed)
    path = random_walk(rng, 20, dims)
    accepted = [path[: 20 - i % 3] + 0.2 * random_walk(rng, 20 - i % 3, dims) for i in range(h)]
    candidates = []
    for j in range(count):
        n = 20 - j % 4
        noise = random_walk(rng, n, dims)
        alpha = 0.6 * j / count
        candidates.append(accepted[0][:n] + alpha * (noise - accepted[0][:n]))
    return accepted, candidates


def check_against_reference(accepted, candidates, beta, out, early_abandon: bool) -> None:
    h = len(accepted)
    left_out = out["l"]
    assert left_out.dtype == np.int64
    assert ((0 <= left_out) & (left_out < h)).all()
    s, threshold, delta, flags = ref_algorithm_2(accepted, candidates, beta, left_out)
    np.testing.assert_allclose(out["s_values"], s, rtol=RTOL)
    assert out["min_s"] == pytest.approx(s.min(), rel=RTOL)
    assert out["threshold"] == pytest.approx(threshold, rel=RTOL)
    # Decisions agree except where the reference delta is within rounding of the threshold
    # (the two sum the cost terms in different orders).
    clear = np.abs(delta - threshold) > RTOL * threshold
    np.testing.assert_array_equal(out["accepted"][clear], flags[clear])
    exact = ~out["abandoned"]
    np.testing.assert_allclose(out["delta"][exact], delta[exact], rtol=RTOL)
    if early_abandon:
        ab = out["abandoned"]
        assert not out["accepted"][ab].any()
        assert (out["delta"][ab] > out["threshold"]).all()
        assert (out["delta"][ab] <= delta[ab] * (1 + RTOL)).all()
    else:
        assert not out["abandoned"].any()


@pytest.mark.parametrize(("h", "dims"), [(2, 1), (3, 2), (5, 8)])
def test_validate_matches_numpy_algorithm_2(h: int, dims: int) -> None:
    accepted, candidates = near_threshold_data(10 + h, h, 40, dims)
    beta = 1.0
    full = _native.dtw_validate(accepted, candidates, beta, 42, early_abandon=False)
    check_against_reference(accepted, candidates, beta, full, early_abandon=False)
    fast = _native.dtw_validate(accepted, candidates, beta, 42, early_abandon=True)
    check_against_reference(accepted, candidates, beta, fast, early_abandon=True)
    # Early abandoning never changes a decision or the left-out draw.
    np.testing.assert_array_equal(fast["accepted"], full["accepted"])
    np.testing.assert_array_equal(fast["l"], full["l"])
    assert 0 < full["accepted"].sum() < len(candidates)
    for key in ("accepted", "l", "delta", "abandoned", "index"):
        assert len(full[key]) == len(candidates)
    np.testing.assert_array_equal(full["index"], np.arange(len(candidates)))


def test_validate_left_out_depends_on_seed_and_index_only() -> None:
    accepted, candidates = near_threshold_data(5, 4, 60, 2)
    whole = _native.dtw_validate(accepted, candidates, 1.0, 7, first_index=100)
    part = _native.dtw_validate(accepted, candidates[25:], 1.0, 7, first_index=125)
    for key in ("accepted", "l", "delta", "abandoned"):
        np.testing.assert_array_equal(whole[key][25:], part[key])
    np.testing.assert_array_equal(part["index"], np.arange(125, 160))
    again = _native.dtw_validate(accepted, candidates, 1.0, 7, first_index=100)
    np.testing.assert_array_equal(again["l"], whole["l"])
    other = _native.dtw_validate(accepted, candidates, 1.0, 8, first_index=100)
    assert (other["l"] != whole["l"]).any()
    # Roughly uniform over 0..H.
    many = _native.dtw_validate(accepted, [candidates[0]] * 800, 1.0, 3)
    counts = np.bincount(many["l"], minlength=4)
    assert counts.min() > 150, counts


def test_validate_two_accepted() -> None:
    rng = np.random.default_rng(6)
    accepted = [random_walk(rng, 10, 2), random_walk(rng, 12, 2)]
    candidate = random_walk(rng, 7, 2)
    out = _native.dtw_validate(accepted, [candidate], 1.5, 1)
    d01 = ref_dtw(accepted[0], accepted[1])
    np.testing.assert_allclose(out["s_values"], [d01, d01], rtol=RTOL)
    assert out["s_values"][0] == out["s_values"][1]
    other = 1 - out["l"][0]
    assert out["delta"][0] == pytest.approx(ref_dtw(candidate, accepted[other]), rel=RTOL)


def test_validate_empty_candidates() -> None:
    accepted = [np.zeros((3, 2)), np.ones((4, 2))]
    out = _native.dtw_validate(accepted, [], 1.0, 0)
    for key in ("accepted", "l", "delta", "abandoned"):
        assert len(out[key]) == 0


def test_validate_errors() -> None:
    two = [np.zeros((3, 2)), np.ones((4, 2))]
    c = [np.zeros((5, 2))]
    with pytest.raises(_native.ArcadeError):
        _native.dtw_validate(two[:1], c, 1.0, 0)
    with pytest.raises(_native.ArcadeError):
        _native.dtw_validate([], c, 1.0, 0)
    for beta in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(_native.ArcadeError):
            _native.dtw_validate(two, c, beta, 0)
    with pytest.raises(_native.ArcadeError):
        _native.dtw_validate(two, [np.zeros((5, 3))], 1.0, 0)
    with pytest.raises(_native.ArcadeError):
        _native.dtw_validate(two, [np.array([[0.0, np.nan]])], 1.0, 0)
    with pytest.raises(_native.ArcadeError):
        _native.dtw_validate([np.zeros((3, 2)), np.ones((4, 3))], c, 1.0, 0)
