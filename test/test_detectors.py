"""Stationarity detectors (sins_ukf_core.detectors): the SHOE statistic against closed forms and its
expected value at rest, the streaming detectors against the statistic over the trailing window
(long streams included), batches, bad readings, and on a real foot-mounted recording."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from numpy.lib.stride_tricks import sliding_window_view

from sins_ukf_core.detectors import QuasiStaticDetector, StationarityDetector, shoe_statistic

G = 9.80665
EPS = np.finfo(float).eps
PYSHOE = Path(__file__).resolve().parents[2] / "shared" / "data" / "pyshoe" / "2017-11-22-11-22-03"


def reference_shoe(a: np.ndarray, w: np.ndarray, sa: float, sw: float, g: float) -> np.ndarray:
    """The paper's formula written out once more, here, for windows ``(..., W, 3)``."""
    mean = a.mean(axis=-2)
    u = mean / np.linalg.norm(mean, axis=-1, keepdims=True)
    acc = ((a - g * u[..., None, :]) ** 2).sum(axis=(-1, -2)) / sa**2
    return (acc + (w**2).sum(axis=(-1, -2)) / sw**2) / a.shape[-2]


def windows(x: np.ndarray, size: int) -> np.ndarray:
    """Trailing windows ``(N - size + 1, size, 3)`` of a stream ``(N, 3)``; row j ends at j + size - 1."""
    return np.swapaxes(sliding_window_view(x, size, axis=0), -1, -2)


def random_unit(rng: np.random.Generator, n: int) -> np.ndarray:
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def mixed_stream(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Rest with noise (tilted), rotation bursts, large accelerations and 150 m/s^2 shocks."""
    a = G * random_unit(rng, 1) + rng.normal(scale=0.01, size=(n, 3))
    w = rng.normal(scale=0.002, size=(n, 3))
    moving = rng.random(n) < 0.2
    a[moving] += rng.normal(scale=5.0, size=(moving.sum(), 3))
    w[moving] += rng.normal(scale=3.0, size=(moving.sum(), 3))
    shocks = rng.random(n) < 0.002
    a[shocks] = 150.0 * random_unit(rng, shocks.sum())
    return a, w


def streaming_tolerance(a: np.ndarray, w: np.ndarray, size: int, sa: float, sw: float) -> np.ndarray:
    """Rounding bound of the streaming statistic at each full window: the running sums are exact
    (fsum) at each re-summing, every ``size`` readings, and then take at most ``size`` add-subtract
    steps, so they involve only the last ``2 size`` readings; each of the sums (up to ``size`` terms
    of ``||a||^2``) and the cancellation ``Q_a - |S_a|^2/W`` err by a few ``eps`` of ``size max||a||^2``,
    which ``1/(W sigma^2)`` scales to ``T``: ``8 size eps (max||a||^2/sigma_a^2 + max||w||^2/sigma_w^2)``
    over the last ``2 size`` readings (8: 2 terms, a factor 4 of headroom)."""
    span = 2 * size
    qa = np.concatenate((np.zeros(span - 1), (a**2).sum(-1)))
    qw = np.concatenate((np.zeros(span - 1), (w**2).sum(-1)))
    worst = (sliding_window_view(qa, span).max(-1) / sa**2 + sliding_window_view(qw, span).max(-1) / sw**2)
    return 8.0 * size * EPS * worst[size - 1:]


# --- the statistic --------------------------------------------------------------------------------

def test_statistic_matches_a_hand_computed_window():
    # a_bar = (0, 0, 9.8): u = z. Residuals (0.1, 0, 0.1) and (-0.1, 0, -0.1): 0.02 + 0.02 m^2/s^4;
    # sum ||w||^2 = 1e-4 + 4e-4. T = (0.04 / 0.1^2 + 5e-4 / 0.01^2) / 2 = (4 + 5) / 2.
    a = np.array([[0.1, 0.0, 9.9], [-0.1, 0.0, 9.7]])
    w = np.array([[0.01, 0.0, 0.0], [0.0, 0.02, 0.0]])
    assert shoe_statistic(a, w, 0.1, 0.01, 9.8) == pytest.approx(4.5, rel=1e-12)
    # g = 9.81: residuals (0.1, 0, 0.09), (-0.1, 0, -0.11): 0.0181 + 0.0221; T = (4.02 + 5) / 2.
    assert shoe_statistic(a, w, 0.1, 0.01, 9.81) == pytest.approx(4.51, rel=1e-12)
    # Turning the body axes (the mounting) changes nothing: only norms enter.
    c, s = math.cos(0.7), math.sin(0.7)
    r_x = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    r = r_x @ np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    assert shoe_statistic(a @ r.T, w @ r.T, 0.1, 0.01, 9.81) == pytest.approx(4.51, rel=1e-12)


def test_statistic_of_one_reading_free_fall_and_batch_shape():
    # W = 1: T = (|a| - g)^2 / sigma_a^2 + ||w||^2 / sigma_w^2; |a| = 10: (0.2/0.1)^2 + (0.03/0.01)^2.
    t = shoe_statistic(np.array([[[6.0, 0.0, 8.0]]]), np.array([[[0.0, 0.03, 0.0]]]), 0.1, 0.01, 9.8)
    assert t.shape == (1,) and t[0] == pytest.approx(4.0 + 9.0, rel=1e-12)
    # Mean zero (free fall): any u gives sum ||a_k||^2 + W g^2 = 2 + 2 * 96.04, over W sigma_a^2 = 2.
    free = shoe_statistic(np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]]), np.zeros((2, 3)), 1.0, 1.0, 9.8)
    assert free == pytest.approx((2.0 + 2.0 * 96.04) / 2.0, rel=1e-12)
    rng = np.random.default_rng(1)
    a, w = rng.normal(size=(4, 2, 7, 3)) + [0.0, 0.0, 9.8], rng.normal(size=(4, 2, 7, 3))
    t = shoe_statistic(a, w, 0.3, 0.2, 9.8)
    assert t.shape == (4, 2)
    np.testing.assert_allclose(t, reference_shoe(a, w, 0.3, 0.2, 9.8), rtol=1e-12)
    with pytest.raises(ValueError, match="readings"):
        shoe_statistic(a, w[..., :2], 0.3, 0.2, 9.8)
    with pytest.raises(ValueError, match="accel_std"):
        shoe_statistic(a, w, 0.0, 0.2, 9.8)


def expected_mean_at_rest(size: int, s_a: float, sa: float, s_w: float, sw: float) -> tuple[float, float]:
    """E[T] and Var[T] at rest with white noise of stds ``s_a``, ``s_w`` per axis (detector ``sa``, ``sw``).

    Write sum ||a_k - g u||^2 = sum ||a_k - a_bar||^2 + W (|a_bar| - g)^2. The spread about the mean is
    ``s_a^2 chi^2`` with 3(W - 1) degrees of freedom; ``|a_bar| - g`` is, to first order in ``s_a/g``,
    the noise of the mean along gravity, N(0, s_a^2/W), so ``W (|a_bar| - g)^2`` is ``s_a^2 chi^2_1``
    (the next term is ``2 s_a^4 / (W g^2)``: 1e-6 relative here). The accelerometer sum is thus
    ``s_a^2 chi^2_{3W-2}`` (the two directions of gravity are fitted, its magnitude is not), the gyro
    sum ``s_w^2 chi^2_{3W}``; T divides them by ``W sa^2`` and ``W sw^2``. Mean of chi^2_k: k, variance 2k.
    """
    ka, kw = s_a**2 / (size * sa**2), s_w**2 / (size * sw**2)
    return ka * (3 * size - 2) + kw * 3 * size, ka**2 * 2 * (3 * size - 2) + kw**2 * 2 * 3 * size


@pytest.mark.parametrize(("size", "s_a", "sa", "s_w", "sw"), [
    (3, 0.01, 0.01, 0.0, 0.01),        # E[T] = 3 - 2/3 = 2.333 (3(1 - 1/W) would be 2.0, 3 would be 3)
    (5, 0.02, 0.01, 0.005, 0.01),      # E[T] = 2.6 * 4 + 3 * 0.25 = 11.15
])
def test_mean_of_the_statistic_at_rest(size, s_a, sa, s_w, sw):
    rng = np.random.default_rng(size)
    n = 40_000
    a = G * random_unit(rng, n)[:, None, :] + rng.normal(scale=s_a, size=(n, size, 3))
    w = rng.normal(scale=s_w, size=(n, size, 3))
    mean, var = expected_mean_at_rest(size, s_a, sa, s_w, sw)
    tolerance = 5.0 * math.sqrt(var / n)   # 5 standard errors of the mean of n independent windows
    assert abs(shoe_statistic(a, w, sa, sw, G).mean() - mean) < tolerance
    # The streaming detector over one long stream at rest, read every W readings (disjoint windows).
    stream_a, stream_w = a.reshape(-1, 3), w.reshape(-1, 3)
    detector = StationarityDetector(size, 1e9, sa, sw, G)
    t = []
    for k in range(len(stream_a)):
        detector.update(stream_a[k], stream_w[k])
        if k % size == size - 1:
            t.append(detector.statistic)
    assert abs(np.mean(t) - mean) < tolerance


# --- streaming --------------------------------------------------------------------------------

@pytest.mark.parametrize("size", [1, 2, 5, 17])
def test_streaming_matches_the_statistic_over_the_trailing_window(size):
    rng = np.random.default_rng(10 + size)
    a, w = mixed_stream(rng, 3000)
    sa, sw, threshold = 0.01, 0.002, 50.0
    detector = StationarityDetector(size, threshold, sa, sw, G)
    decisions, t = [], []
    for k in range(len(a)):
        decisions.append(detector.update(a[k], w[k]))
        t.append(detector.statistic)
    assert all(type(d) is bool for d in decisions)
    assert decisions[:size - 1] == [False] * (size - 1) and all(x == math.inf for x in t[:size - 1])
    expected = reference_shoe(windows(a, size), windows(w, size), sa, sw, G)
    t = np.array(t[size - 1:])
    assert np.all(np.abs(t - expected) <= streaming_tolerance(a, w, size, sa, sw) + 1e-12 * expected)
    clear = np.abs(expected - threshold) > 1e-6 * threshold
    assert np.array_equal(np.array(decisions[size - 1:])[clear], (expected < threshold)[clear])
    assert 0 < detector.stationary_count < len(a) - size + 1
    assert detector.stationary_count == int(np.sum(decisions)) == int(np.sum(expected < threshold))
    assert detector.moving_count == len(a) - size + 1 - detector.stationary_count


def test_a_long_stream_keeps_its_precision():
    """1e5 readings: without re-summing, the running sums would drift with the add-subtract steps
    (and after the 150 m/s^2 shocks); the error must stay within the bound of the last 2W readings."""
    rng = np.random.default_rng(7)
    size, sa, sw = 5, 0.00098, 8.7266463e-5
    a, w = mixed_stream(rng, 100_000)
    detector = StationarityDetector(size, 1e7, sa, sw, G)
    t = np.empty(len(a))
    for k in range(len(a)):
        detector.update(a[k], w[k])
        t[k] = detector.statistic
    expected = reference_shoe(windows(a, size), windows(w, size), sa, sw, G)
    error = np.abs(t[size - 1:] - expected)
    assert np.all(error <= streaming_tolerance(a, w, size, sa, sw) + 1e-12 * expected)
    at_rest = expected < 1e4
    assert at_rest.sum() > 10_000 and np.max(error[at_rest] / expected[at_rest]) < 1e-8


def test_the_threshold_is_strict():
    # W = 1, g = 8, |a| = 8.5, sigma_a = 0.5: T = (0.5 / 0.5)^2 = 1 exactly (all binary fractions).
    for threshold, stationary in ((1.0, False), (1.0 + 1e-12, True)):
        for shape in ((), (2,)):
            detector = StationarityDetector(1, threshold, 0.5, 1.0, 8.0)
            decision = detector.update(np.broadcast_to([0.0, 8.5, 0.0], (*shape, 3)), np.zeros((*shape, 3)))
            assert np.all(decision == stationary) and np.all(detector.statistic == 1.0)


def test_means_counters_and_reset():
    rng = np.random.default_rng(3)
    a, w = mixed_stream(rng, 23)
    detector = StationarityDetector(5, 100.0, 0.01, 0.002, G)
    assert detector.mean_accel_b is None and not detector.ready
    for k in range(3):
        assert detector.update(a[k], w[k]) is False
    np.testing.assert_allclose(detector.mean_accel_b, a[:3].mean(0), rtol=1e-12)
    for k in range(3, len(a)):
        detector.update(list(a[k]), tuple(w[k]))   # sequences work as arrays do
    assert detector.ready and detector.batch_shape == ()
    np.testing.assert_allclose(detector.mean_accel_b, a[-5:].mean(0), rtol=1e-12)
    np.testing.assert_allclose(detector.mean_gyro_b, w[-5:].mean(0), rtol=1e-9, atol=1e-15)
    assert detector.stationary_count + detector.moving_count == len(a) - 4
    with pytest.raises(ValueError, match="one filter"):
        detector.update(np.zeros((2, 3)), np.zeros((2, 3)))
    detector.reset()
    assert detector.stationary_count == detector.moving_count == 0 and detector.statistic == math.inf
    assert detector.batch_shape is None and detector.mean_gyro_b is None
    assert detector.update(np.zeros((2, 3)), np.zeros((2, 3))).shape == (2,)   # a batch after reset
    with pytest.raises(ValueError, match="window"):
        StationarityDetector(0, 1.0, 0.01, 0.01)
    with pytest.raises(ValueError, match="threshold"):
        StationarityDetector(5, -1.0, 0.01, 0.01)


def test_a_non_finite_reading_means_moving_exactly_while_it_is_in_the_window():
    rng = np.random.default_rng(4)
    size = 5
    a = G * np.array([0.0, 0.0, 1.0]) + rng.normal(scale=0.01, size=(60, 3))
    w = rng.normal(scale=0.001, size=(60, 3))
    a[20, 1] = np.nan
    w[37, 2] = np.inf
    detector = StationarityDetector(size, 100.0, 0.01, 0.01, G)
    decisions = [detector.update(a[k], w[k]) for k in range(len(a))]
    for k in range(size - 1, len(a)):
        bad = (20 <= k < 20 + size) or (37 <= k < 37 + size)
        assert decisions[k] is (not bad), k
    assert detector.statistic == pytest.approx(reference_shoe(a[-size:], w[-size:], 0.01, 0.01, G), rel=1e-9)


# --- motion -------------------------------------------------------------------------------------

def test_rotation_is_moving_and_rest_is_stationary():
    """200 Hz, OpenShoe-like tuning (sigma_a 0.01 m/s^2, sigma_w 0.1 deg/s, gamma 3e4, W 5). One
    reading at 1 rad/s alone adds 1 / (W sigma_w^2) = 6.6e4 > gamma to T; rest gives about 5.6."""
    rng = np.random.default_rng(5)
    n, dt, rate = 400, 1.0 / 200.0, 1.0
    rotating = (np.arange(n) >= 150) & (np.arange(n) < 250)
    angle = np.cumsum(np.where(rotating, rate * dt, 0.0))   # about body x: gravity turns in body axes
    a = G * np.stack((np.zeros(n), np.sin(angle), np.cos(angle)), -1) + rng.normal(scale=0.01, size=(n, 3))
    w = np.where(rotating[:, None], [rate, 0.0, 0.0], 0.0) + rng.normal(scale=0.1 * np.pi / 180, size=(n, 3))
    detector = StationarityDetector(5, 3e4, 0.01, 0.1 * np.pi / 180, G)
    decisions = np.array([detector.update(a[k], w[k]) for k in range(n)])
    any_rotating = sliding_window_view(rotating, 5).any(-1)
    assert np.array_equal(decisions[4:], ~any_rotating)


def test_steady_acceleration_without_rotation_is_invisible_to_shoe():
    """The documented blind spot: a horizontal a_h without rotation only changes |a_bar| - g."""
    for a_h in (0.3, 2.0):
        a = np.tile([a_h, 0.0, G], (12, 1))
        detector = StationarityDetector(5, 1e9, 0.01, 0.01, G)
        for k in range(12):
            detector.update(a[k], np.zeros(3))
        assert detector.statistic == pytest.approx((math.hypot(a_h, G) - G) ** 2 / 0.01**2, rel=1e-6)
    assert (math.hypot(0.3, G) - G) ** 2 / 0.01**2 < 0.25


def test_a_batch_decides_filter_by_filter():
    rng = np.random.default_rng(6)
    n, size, sa, sw, threshold = 300, 4, 0.01, 0.002, 50.0
    a = G * random_unit(rng, 6)[:, None, :] + rng.normal(scale=0.01, size=(6, n, 3))
    w = rng.normal(scale=0.002, size=(6, n, 3))
    for f in range(6):   # filter f rotates over its own stretch of readings
        w[f, 40 * f + 20:40 * f + 60] += [0.0, 0.0, 2.0]
    a, w = a.reshape(2, 3, n, 3), w.reshape(2, 3, n, 3)
    batch = StationarityDetector(size, threshold, sa, sw, G)
    singles = [[StationarityDetector(size, threshold, sa, sw, G) for _ in range(3)] for _ in range(2)]
    decisions = np.empty((n, 2, 3), dtype=bool)
    for k in range(n):
        decisions[k] = batch.update(a[:, :, k], w[:, :, k])
        for i, j in np.ndindex(2, 3):
            assert singles[i][j].update(a[i, j, k], w[i, j, k]) is bool(decisions[k, i, j])
        if k >= size - 1:
            expected = reference_shoe(a[:, :, k - size + 1:k + 1], w[:, :, k - size + 1:k + 1], sa, sw, G)
            np.testing.assert_allclose(batch.statistic, expected, rtol=1e-9)
    assert batch.batch_shape == (2, 3) and decisions.dtype == bool
    assert not decisions[:size - 1].any()
    moving = ~decisions[size - 1:].reshape(-1, 6)
    for f in range(6):
        assert moving[40 * f + 20:40 * f + 60, f].all() and moving[:, f].sum() < 60
    assert batch.stationary_count + batch.moving_count == 6 * (n - size + 1)
    assert batch.moving_count == moving.sum()
    np.testing.assert_allclose(batch.mean_gyro_b, w[:, :, -size:].mean(2), rtol=1e-9, atol=1e-15)
    with pytest.raises(ValueError, match=r"\(2, 3, 3\)"):
        batch.update(np.zeros((3, 3)), np.zeros((3, 3)))


# --- quasi-static ---------------------------------------------------------------------------------

def test_quasi_static_closed_forms():
    """Tolerances 0.05 m/s^2 and 0.1 rad/s, W = 10, readings without noise: hand-computed margins.
    Each case runs one filter and a batch of two: filter 0 of the batch as the single filter,
    filter 1 with the same specific force and no rotation (it passes on ``accel_ok`` alone)."""
    def decide(a_row, w_rows, accel_ok):
        detector, batch = QuasiStaticDetector(10, 0.05, 0.1, G), QuasiStaticDetector(10, 0.05, 0.1, G)
        decisions = []
        for k in range(len(w_rows)):
            decisions.append(detector.update(np.array(a_row), w_rows[k]))
            both = batch.update(np.array([a_row, a_row]), np.stack((w_rows[k], np.zeros(3))))
            assert both[0] == decisions[-1] and both[1] == (k >= 9 and accel_ok)
        return decisions, detector
    still = np.zeros((15, 3))
    assert decide([0.0, 0.0, G + 0.04], still, True)[0] == [False] * 9 + [True] * 6
    assert not any(decide([0.0, 0.0, G - 0.06], still, False)[0])
    # Horizontal 0.9 m/s^2: |a| - g = 0.0412 (passes: the blind spot); 1.1 m/s^2: 0.0614 (fails).
    assert decide([0.9, 0.0, G], still, True)[0][-1]
    assert not decide([1.1, 0.0, G], still, False)[0][-1]
    spin = still.copy()
    spin[12] = [0.0, 0.1, 0.0]                # |w| = 0.1: not below the tolerance
    decisions, detector = decide([0.0, 0.0, G], spin, True)
    assert decisions == [False] * 9 + [True] * 3 + [False] * 3
    assert detector.max_rate_rad_s == pytest.approx(0.1) and detector.accel_error_m_s2 == pytest.approx(0.0)
    spin[12] = [0.0, 0.0999, 0.0]
    assert decide([0.0, 0.0, G], spin, True)[0][-1]
    spin[12, 0] = np.nan                      # a non-finite rate counts as too fast
    assert not decide([0.0, 0.0, G], spin, True)[0][-1]
    detector = QuasiStaticDetector(10, 0.05, 0.1, G)
    decisions = [detector.update([0.0, 0.0, G], spin[k] if k < 15 else np.zeros(3)) for k in range(23)]
    assert decisions == [False] * 9 + [True] * 3 + [False] * 10 + [True]   # out of the window at 22
    np.testing.assert_array_equal(detector.mean_gyro_b, np.zeros(3))      # and out of the means


def test_quasi_static_streaming_and_batch_match_the_window():
    rng = np.random.default_rng(8)
    n, size, tol_a, tol_w = 20_000, 20, 0.05, 0.3
    a = G * np.array([0.0, 0.6, 0.8]) + rng.normal(scale=0.3, size=(3, n, 3))   # vibration averages out
    a[:, rng.random(n) < 0.05] += 1.0
    w = rng.normal(scale=0.06, size=(3, n, 3))
    single = QuasiStaticDetector(size, tol_a, tol_w, G)
    batch = QuasiStaticDetector(size, tol_a, tol_w, G)
    got = np.array([single.update(a[0, k], w[0, k]) for k in range(n)])
    got_batch = np.array([batch.update(a[:, k], w[:, k]) for k in range(n)])
    error = np.linalg.norm(windows(a[0], size).mean(1), axis=-1) - G
    fastest = np.linalg.norm(windows(w[0], size), axis=-1).max(-1)
    clear = np.abs(np.abs(error) - tol_a) > 1e-9
    expected = (np.abs(error) < tol_a) & (fastest < tol_w)
    assert 0.05 < expected.mean() < 0.95
    assert not got[:size - 1].any() and np.array_equal(got[size - 1:][clear], expected[clear])
    assert np.array_equal(got_batch[:, 0], got)
    assert single.accel_error_m_s2 == pytest.approx(error[-1], abs=1e-12)
    assert single.max_rate_rad_s == pytest.approx(fastest[-1], rel=1e-12)
    np.testing.assert_allclose(batch.mean_accel_b, a[:, -size:].mean(1), rtol=1e-12)
    assert batch.stationary_count == got_batch[size - 1:].sum()


# --- a real recording -------------------------------------------------------------------------------

def load_pyshoe(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    imu, truth = [], []
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        wanted = [c for c in reader.connections if c.topic in ("/imu/data", "/ground_truth/odometry")]
        for connection, _, raw in reader.messages(connections=wanted):
            msg = reader.deserialize(raw, connection.msgtype)
            stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
            if connection.topic == "/imu/data":
                f, r = msg.linear_acceleration, msg.angular_velocity
                imu.append((stamp, f.x, f.y, f.z, r.x, r.y, r.z))
            else:
                p = msg.pose.pose.position
                truth.append((stamp, p.x, p.y, p.z))
    imu, truth = np.array(imu), np.array(truth)
    assert np.array_equal(imu[:, 0], truth[:, 0])   # one VICON position per IMU reading (META.yaml)
    return imu[:, 0], imu[:, 1:4], imu[:, 4:7], truth[:, 1:]


def foot_speed(t: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Speed (m/s) of the VICON marker: positions median-filtered over 9 readings (45 ms; the VICON
    track has 1-4 reading jumps of 1-3 cm, marker swaps, that a plain difference turns into 1.5 m/s),
    then central differences over +-2 readings. NaN at the two ends."""
    padded = np.pad(p, ((4, 4), (0, 0)), mode="edge")
    smooth = np.median(sliding_window_view(padded, 9, axis=0), axis=-1)
    speed = np.full(len(t), np.nan)
    speed[2:-2] = np.linalg.norm(smooth[4:] - smooth[:-4], axis=-1) / (t[4:] - t[:-4])
    return speed


@pytest.mark.skipif(not PYSHOE.is_dir(), reason="the pyshoe recordings (../shared/data/pyshoe) are not here")
def test_foot_mounted_recording_stance_and_swing():
    """pyshoe 2017-11-22-11-22-03 (6490 readings, 200 Hz). A decision covers readings n-4..n: it is
    compared with the foot's speed at the window's middle, n-2. Measured: SHOE with the pyshoe
    authors' tuning (W 5, sigma_a 0.00098 m/s^2, sigma_w 8.7266463e-5 rad/s, g 9.8029, gamma 1e7)
    flags 87.4 % of the 2539 readings slower than 0.05 m/s as stationary and none of the 2018
    faster than 1 m/s; the quasi-static test (W 20, 0.2 m/s^2, 0.5 rad/s) 82 % and 0.0 %."""
    t, a, w, p = load_pyshoe(PYSHOE)
    speed = foot_speed(t, p)
    shoe = StationarityDetector(5, 1e7, 0.00098, 8.7266463e-5, 9.8029)
    zupt = np.array([shoe.update(a[k], w[k]) for k in range(len(t))])[2:]
    quasi = QuasiStaticDetector(20, 0.2, 0.5, 9.8029)
    tilt = np.array([quasi.update(a[k], w[k]) for k in range(len(t))])[9:]
    figures = {}
    for name, decisions in (("shoe", zupt), ("quasi_static", tilt)):
        s = speed[:len(decisions)]
        slow, fast = s < 0.05, s > 1.0
        assert slow.sum() > 2000 and fast.sum() > 1500
        figures[name] = (decisions[slow].mean(), decisions[fast].mean())
    print(f"stationary fraction (slow < 0.05 m/s, fast > 1 m/s): {figures}")
    assert figures["shoe"][0] > 0.8 and figures["shoe"][1] < 0.01
    assert figures["quasi_static"][0] > 0.7 and figures["quasi_static"][1] < 0.01
