"""Stationarity detectors: when a zero-velocity (ZUPT) or zero-rate (ZARU) update, or gravity as a
tilt reference, may be applied.

Readings are the IMU's, in body axes (the sensor axes turned by the mounting rotation, as the
:class:`~sins_ukf_core.estimator.Estimator` takes them): ``accel_b`` specific force in m/s^2
(gravity reaction included, REP 145: about ``+g`` up at rest), ``gyro_b`` angular rate in rad/s.
Both tests only use norms, so the mounting rotation does not change them; the window means they
report do turn with it.

- :func:`shoe_statistic`: the SHOE test statistic (the generalised likelihood-ratio test of Skog,
  Handel, Nilsson, Rantakokko, "Zero-velocity detection -- an algorithm evaluation", IEEE Trans.
  Biomed. Eng. 57(11), 2010), directly over windows ``(..., W, 3)``.
- :class:`StationarityDetector`: the same test, streaming over the trailing ``window`` readings
  at O(1) per reading (zero velocity *and* zero rate: a ZUPT and a ZARU).
- :class:`QuasiStaticDetector`: mean specific force of magnitude ``g`` and no rotation over the
  trailing window (a vehicle at constant velocity passes: gravity as a tilt reference, no ZUPT).

Streaming: each detector keeps a ring buffer of the last ``window`` readings and running sums over
it; a reading is added and the one leaving the window subtracted. Running sums of numbers that
cancel lose precision with every add and subtract, so the sums are recomputed from the buffer
(``math.fsum`` / ``numpy.sum``) every ``window`` readings, and at once whenever the result is not
finite: a NaN or inf reading makes the decisions False ("moving") exactly while it is in the window.
The detectors count readings, not time: after a gap in the stream, :meth:`reset` them.

One filter or a batch: the first :meth:`update` fixes the shape. Readings ``(3,)`` make a single
filter, run in plain Python floats (numpy's per-call overhead on 3-vectors would cost several times
more): ``update`` returns a Python ``bool`` and ``statistic`` is a ``float``. Readings ``(..., 3)``
with a leading batch shape make independent filters run as arrays: ``update`` returns a bool array
of the batch shape, each filter deciding on its own readings.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from .constants import STANDARD_GRAVITY_M_S2


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be positive and finite, got {value!r}")
    return value


def shoe_statistic(accel_b: np.ndarray, gyro_b: np.ndarray, accel_std_m_s2: float,
                   gyro_std_rad_s: float, gravity_m_s2: float) -> np.ndarray:
    """SHOE statistic ``T`` (dimensionless) of windows of readings ``(..., W, 3)``; returns ``(...,)``.

    The paper's form (Skog et al. 2010, the GLRT "SHOE" detector), over the ``W`` readings
    ``k`` of a window::

        T = 1/W sum_k ( ||a_k - g a_bar/||a_bar|| ||^2 / sigma_a^2 + ||w_k||^2 / sigma_w^2 ),

    zero velocity when ``T < gamma``. ``a_k`` (``accel_b``, m/s^2) and ``w_k`` (``gyro_b``, rad/s)
    are the readings in body axes; ``a_bar`` the window's mean specific force, whose direction
    stands in for the unknown direction of gravity in body axes (the likelihood is maximised over
    it: the GLRT), while its magnitude is the known ``g`` (``gravity_m_s2``; normal gravity
    at the site, :func:`~sins_ukf_core.earth.normal_gravity_magnitude`, not 9.80665 m/s^2 if the
    accelerometer is good enough to tell). ``sigma_a`` (``accel_std_m_s2``) and ``sigma_w``
    (``gyro_std_rad_s``) are the white-noise standard deviations per axis and reading that the
    hypothesis "at rest" assumes; in practice they are tuning weights: only ``gamma sigma_a^2`` and
    ``sigma_a / sigma_w`` change the decisions. The paper's ``gamma`` on ``T`` is a monotone
    transform of the likelihood-ratio threshold, so it is chosen on data, not from the noise.

    At rest with true noise stds ``s_a``, ``s_w``, ``E[T] = (3 - 2/W) s_a^2/sigma_a^2 + 3 s_w^2/
    sigma_w^2`` (up to ``s_a^2/g^2``): fitting the direction of gravity takes two of the ``3W``
    degrees of freedom of the accelerometer term (its magnitude is given, not fitted).

    A window whose mean is exactly zero (free fall) has no direction; the sum is then the same for
    every unit vector ``u``, ``sum ||a_k||^2 + W g^2``, and that is what is returned.
    """
    a = np.asarray(accel_b, dtype=float)
    w = np.asarray(gyro_b, dtype=float)
    if a.shape != w.shape or a.ndim < 2 or a.shape[-1] != 3 or a.shape[-2] < 1:
        raise ValueError(f"readings must be two arrays (..., W, 3) of one shape, got {a.shape} and {w.shape}")
    inv_var_a = 1.0 / _positive("accel_std_m_s2", accel_std_m_s2) ** 2
    inv_var_w = 1.0 / _positive("gyro_std_rad_s", gyro_std_rad_s) ** 2
    g = _positive("gravity_m_s2", gravity_m_s2)
    mean = a.mean(axis=-2)
    norm = np.linalg.norm(mean, axis=-1, keepdims=True)
    u = np.where(norm > 0.0, mean / np.where(norm > 0.0, norm, 1.0), np.array([1.0, 0.0, 0.0]))
    residual = a - g * u[..., None, :]
    acc = np.einsum("...ki,...ki->...", residual, residual)
    rot = np.einsum("...ki,...ki->...", w, w)
    return (acc * inv_var_a + rot * inv_var_w) / a.shape[-2]


class _TrailingWindow:
    """The ring buffer, running sums, shape handling and counters both detectors share.

    Each reading becomes a row of ``_COLUMNS`` numbers, ``[a (3), w (3), extras]``; the window's
    sums of the rows are kept current. A single filter keeps rows as tuples of floats, a batch as
    an array ``(window, *batch_shape, _COLUMNS)``.
    """

    _COLUMNS = 6

    def __init__(self, window: int) -> None:
        if int(window) != window or window < 1:
            raise ValueError(f"window must be a whole number of readings >= 1, got {window!r}")
        self.window = int(window)
        self.reset()

    def reset(self) -> None:
        """Forget the readings, the counters and the batch shape (the next reading fixes it again)."""
        self.batch_shape: tuple[int, ...] | None = None
        self._filled = 0
        self._index = 0
        self._rows: list | np.ndarray = []
        self._sums: list | np.ndarray = []
        self.stationary_count = 0
        """Full-window decisions "stationary", summed over the batch."""
        self.moving_count = 0
        """Full-window decisions "moving", summed over the batch (readings before the window
        filled are in neither count)."""

    @property
    def ready(self) -> bool:
        """Whether ``window`` readings have arrived since the last reset (decisions are made)."""
        return self._filled == self.window

    def _start(self, accel_b: object, gyro_b: object) -> None:
        shape = np.shape(accel_b)
        if shape != np.shape(gyro_b) or len(shape) < 1 or shape[-1] != 3:
            raise ValueError(f"readings must be (..., 3) of one shape, got {shape} and {np.shape(gyro_b)}")
        self.batch_shape = shape[:-1]
        if self.batch_shape == ():
            self._rows = [(0.0,) * self._COLUMNS] * self.window
            self._sums = [0.0] * self._COLUMNS
        else:
            self._rows = np.zeros((self.window, *self.batch_shape, self._COLUMNS))
            self._sums = np.zeros((*self.batch_shape, self._COLUMNS))

    def _push(self, row: tuple) -> list:
        """Single filter: add ``row`` to the window, drop the oldest; the sums over the window."""
        i = self._index
        old = self._rows[i]
        self._rows[i] = row
        self._index = i = (i + 1) % self.window
        if self._filled < self.window:
            self._filled += 1
        if i == 0:
            self._sums = [math.fsum(column) for column in zip(*self._rows, strict=True)]
        else:
            self._sums = [s + r - o for s, r, o in zip(self._sums, row, old, strict=True)]
        return self._sums

    def _push_batch(self, row: np.ndarray) -> np.ndarray:
        """A batch: :meth:`_push` for rows ``(*batch_shape, _COLUMNS)``."""
        i = self._index
        self._sums += row - self._rows[i]
        self._rows[i] = row
        self._index = i = (i + 1) % self.window
        if self._filled < self.window:
            self._filled += 1
        if i == 0:
            self._sums = self._rows.sum(axis=0)
        return self._sums

    def _resum(self) -> list | np.ndarray:
        """The sums recomputed from the buffer (after a non-finite result)."""
        if self.batch_shape == ():
            self._sums = [math.fsum(column) for column in zip(*self._rows, strict=True)]
        else:
            self._sums = self._rows.sum(axis=0)
        return self._sums

    def _update_other(self, accel_b: object, gyro_b: object) -> bool | np.ndarray:
        """The first reading (fixes the shape), and every reading of a batch: the detector's row of
        the readings (``_batch_row``) into the window, its decision (``_batch_decision``) on the sums
        once the window is full."""
        if self.batch_shape is None:
            self._start(accel_b, gyro_b)
            if self.batch_shape == ():
                return self.update(accel_b, gyro_b)
        a, w = _batch_readings(self.batch_shape, accel_b, gyro_b)
        sums = self._push_batch(self._batch_row(a, w))
        if self._filled < self.window:
            return np.zeros(self.batch_shape, dtype=bool)
        decision = self._batch_decision(sums)
        self._count(decision)
        return decision

    def _count(self, decision: bool | np.ndarray) -> None:
        if self.batch_shape == ():
            if decision:
                self.stationary_count += 1
            else:
                self.moving_count += 1
        else:
            stationary = int(np.count_nonzero(decision))
            self.stationary_count += stationary
            self.moving_count += decision.size - stationary

    def _mean(self, first: int) -> np.ndarray | None:
        if self.batch_shape is None or self._filled == 0:
            return None
        sums = np.asarray(self._sums, dtype=float)
        return sums[..., first:first + 3] / self._filled

    @property
    def mean_accel_b(self) -> np.ndarray | None:
        """Mean specific force over the window, body axes, m/s^2, ``(*batch_shape, 3)`` (over the
        readings so far before the window is full; None before the first). At rest it is the
        reaction to gravity plus the accelerometer bias: the reference of a gravity-tilt update."""
        return self._mean(0)

    @property
    def mean_gyro_b(self) -> np.ndarray | None:
        """Mean angular rate over the window, body axes, rad/s, ``(*batch_shape, 3)`` (as
        :attr:`mean_accel_b`). At rest it is the gyro bias plus the Earth rate: a ZARU's reading."""
        return self._mean(3)

    def _rows_array(self) -> np.ndarray:
        """The rows in the window, oldest first, ``(filled, *batch_shape, _COLUMNS)``."""
        rows = np.asarray(self._rows, dtype=float)
        if self._filled < self.window:
            return rows[:self._filled]
        return np.roll(rows, -self._index, axis=0)


def _floats(reading: object) -> list:
    """A single filter's reading as 3 Python floats (``tolist`` is ten times faster than iterating
    a numpy array, whose items are numpy scalars with slow arithmetic)."""
    if type(reading) is np.ndarray and reading.shape == (3,):
        return reading.tolist()
    values = reading.tolist() if isinstance(reading, np.ndarray) else list(reading)
    if len(values) != 3 or not all(isinstance(v, float | int) for v in values):
        raise ValueError(f"this detector runs one filter: readings must be (3,), got {np.shape(reading)}")
    return values


class StationarityDetector(_TrailingWindow):
    """The SHOE zero-velocity detector (:func:`shoe_statistic`), streaming over the trailing window.

    ``update(accel_b, gyro_b)`` takes one reading (``(3,)`` m/s^2 and rad/s, body axes, or
    ``(*batch_shape, 3)``) and returns whether the last ``window`` readings, this one included,
    pass ``T < threshold``: False until ``window`` readings have arrived. The decision for readings
    ``n - W + 1 .. n`` comes with reading ``n``: the paper's window starting at ``n - W + 1``, so it
    lags the middle of the window by ``(W - 1)/2`` readings (10 ms for W = 5 at 200 Hz).
    ``statistic`` is the last ``T`` (inf before a full window).

    The statistic from running sums of ``a``, ``||a||^2`` and ``||w||^2`` over the window
    (``S_a``, ``Q_a``, ``Q_w``; ``u = S_a/|S_a|``)::

        sum ||a_k - g u||^2 = Q_a - 2 g |S_a| + W g^2 = (Q_a - |S_a|^2/W) + W (|S_a|/W - g)^2,

    the second form splitting the spread about the mean (clamped at zero against rounding) from the
    error of the mean's magnitude. ``Q_a`` and ``|S_a|^2/W`` are each about ``W g^2`` (~500 m^2/s^4
    for W = 5) and cancel to ``~3 (W - 1) s_a^2``: the rounding error of ``T`` is a few ``W eps g^2 /
    sigma_a^2`` (1e-9 for W = 5, sigma_a = 0.01 m/s^2, against ~6 at rest), and the re-summing keeps
    it there for ever (measured over 1e5 readings: 1e-9 relative at rest; 5e-8 and growing without
    re-summing).

    What SHOE cannot see: an acceleration that is steady over the window and comes without rotation.
    It enters only through ``|a_bar| - g``, which a horizontal ``a_h`` changes by ``~a_h^2 / (2 g)``
    (0.3 m/s^2 -> 0.005 m/s^2: ``T`` grows by 0.2 at sigma_a = 0.01 m/s^2). A foot's swing always
    rotates (several rad/s), so this does not matter there; a car speeding up on a straight road
    passes as "stationary" unless its vibration gives it away, so a vehicle's ZUPT wants a second
    witness (wheel speed below a threshold), not SHOE alone.

    Parameters (see :func:`shoe_statistic` for their meaning): ``window`` W (readings),
    ``threshold`` gamma, ``accel_std_m_s2`` sigma_a, ``gyro_std_rad_s`` sigma_w, ``gravity_m_s2`` g.
    Typical values:

    - Foot-mounted, the pyshoe data (LORD 3DM-GX3-25, 200 Hz): the pyshoe authors (Wagstaff et al.
      2020; github.com/utiasSTARS/pyshoe, ``ins_tools/EKF.py`` ``SHOE``, ``ins_demos.py``,
      ``run_threshold_optimization.py``) use W = 5, sigma_a = 0.00098 m/s^2, sigma_w =
      8.7266463e-5 rad/s (0.005 deg/s), g = 9.8029 m/s^2, and gamma 1e7 (walking, stairs), 5e7
      (hallway), 3.5e8 (running); their per-trial optimum is searched over 1e5..1e9. Their SHOE
      decides on non-overlapping blocks of W readings; this one on the trailing W at every reading.
      ``INS`` defaults sigma_a = 0.01 m/s^2, sigma_w = 0.1 deg/s are OpenShoe's (Skog, Nilsson:
      ``settings.m``, with W = 3, gamma = 0.3e5), always overridden by pyshoe's scripts.
      Measured on trial 2017-11-22-11-22-03 with the authors' W, sigmas and gamma = 1e7
      (``test/test_detectors.py``): 87 % of the readings where the VICON foot speed is below 0.05
      m/s are flagged stationary, none where it is above 1 m/s (gamma = 5e7: 97 % and 0.1 %).
    - A car or a ground robot: sigma_a, sigma_w at the IMU's real noise per reading at standstill
      (engine running: vibration is far above the datasheet noise; measure it on a recording),
      a window of 0.2 to 0.5 s. With white noise of exactly those stds, ``W T`` is chi-square with
      ``6 W - 2`` degrees of freedom at rest, so its 99.9 % quantile over W is a floor for gamma:
      11.4 (W = 5), 8.6 (W = 20), 7.6 (W = 50); two to three times that in practice. And see the
      blind spot above: gate the ZUPT with the wheel speed.
    """

    _COLUMNS = 8  # a (3), w (3), ||a||^2, ||w||^2

    def __init__(self, window: int, threshold: float, accel_std_m_s2: float, gyro_std_rad_s: float,
                 gravity_m_s2: float = STANDARD_GRAVITY_M_S2) -> None:
        self.threshold = _positive("threshold", threshold)
        self.accel_std_m_s2 = _positive("accel_std_m_s2", accel_std_m_s2)
        self.gyro_std_rad_s = _positive("gyro_std_rad_s", gyro_std_rad_s)
        self.gravity_m_s2 = _positive("gravity_m_s2", gravity_m_s2)
        super().__init__(window)
        self._k_a = 1.0 / (self.window * self.accel_std_m_s2**2)
        self._k_w = 1.0 / (self.window * self.gyro_std_rad_s**2)
        self._offset_w: tuple[float, float, float] | np.ndarray = (0.0, 0.0, 0.0)
        self._adaptive: tuple[float, float] | None = None

    def adapt(self, ratio: float, window: int, ceiling: float) -> None:
        """An adaptive threshold: ``min(max(threshold, ratio * T_min), ceiling)``, ``T_min`` the least
        statistic of the trailing ``window`` decisions (a stride's valley: a fast gait's stances never
        get as still as a slow one's, so their valley is higher; the ceiling keeps continuous motion,
        whose valley keeps rising, from being called still). ``ratio`` 0: a fixed threshold."""
        self._adaptive = None if ratio == 0.0 else (_positive("ratio", ratio), _positive("ceiling", ceiling))
        self._recent = deque(maxlen=int(window))

    def _decide(self, t: float | np.ndarray) -> bool | np.ndarray:
        """``T < gamma``, gamma fixed or adapted (:meth:`adapt`)."""
        if self._adaptive is None:
            return t < self.threshold
        ratio, ceiling = self._adaptive
        self._recent.append(t)
        valley = np.min(self._recent, axis=0) if self.batch_shape else min(self._recent)
        return t < np.minimum(np.maximum(self.threshold, ratio * valley), ceiling)

    def refer_to(self, gravity_m_s2: float | np.ndarray, gyro_offset_b: np.ndarray, threshold: float) -> None:
        """Judge rest against readings taken at rest (a levelling window's means): ``|a_bar|``
        against ``gravity_m_s2`` (m/s^2; the accelerometer's bias along gravity included), the rates
        less ``gyro_offset_b`` (rad/s, body axes; the gyro bias and the Earth rate), with
        ``threshold``: the biases no longer enter ``T``, so the threshold need not cover them.
        ``sum ||w_k - b||^2 = Q_w - 2 b . S_w + W ||b||^2`` keeps the statistic O(1)."""
        self.gravity_m_s2 = gravity_m_s2 if np.ndim(gravity_m_s2) else float(gravity_m_s2)
        offset = np.asarray(gyro_offset_b, dtype=float)
        self._offset_w = tuple(offset.tolist()) if offset.shape == (3,) else offset
        self.threshold = _positive("threshold", threshold)

    def reset(self) -> None:
        super().reset()
        if getattr(self, "_recent", None) is not None:
            self._recent.clear()
        self.statistic: float | np.ndarray = math.inf
        """The last ``T`` (dimensionless; ``(*batch_shape,)`` for a batch); inf before a full window."""

    def update(self, accel_b: object, gyro_b: object) -> bool | np.ndarray:
        """Add one reading; whether the trailing window is stationary (see the class docstring)."""
        if self.batch_shape == ():
            ax, ay, az = a = _floats(accel_b)
            wx, wy, wz = w = _floats(gyro_b)
            sums = self._push((*a, *w, ax * ax + ay * ay + az * az, wx * wx + wy * wy + wz * wz))
            if self._filled < self.window:
                return False
            t = self._statistic(sums)
            if not math.isfinite(t):
                t = self._statistic(self._resum())
            self.statistic = t
            decision = bool(self._decide(t))
            if decision:
                self.stationary_count += 1
            else:
                self.moving_count += 1
            return decision
        return self._update_other(accel_b, gyro_b)

    def _statistic(self, sums: list) -> float:
        sx, sy, sz, wx, wy, wz, qa, qw = sums
        s2 = sx * sx + sy * sy + sz * sz
        spread = max(qa - s2 / self.window, 0.0)
        mag = math.sqrt(s2) / self.window - self.gravity_m_s2
        bx, by, bz = self._offset_w
        rot = max(qw - 2.0 * (bx * wx + by * wy + bz * wz) + self.window * (bx * bx + by * by + bz * bz), 0.0)
        return self._k_a * (spread + self.window * mag * mag) + self._k_w * rot

    def _batch_row(self, a: np.ndarray, w: np.ndarray) -> np.ndarray:
        return np.concatenate((a, w, np.einsum("...i,...i->...", a, a)[..., None],
                               np.einsum("...i,...i->...", w, w)[..., None]), axis=-1)

    def _batch_decision(self, sums: np.ndarray) -> np.ndarray:
        t = self._batch_statistic(sums)
        if not np.isfinite(t).all():
            t = self._batch_statistic(self._resum())
        self.statistic = t
        return self._decide(t)

    def _batch_statistic(self, sums: np.ndarray) -> np.ndarray:
        s = sums[..., :3]
        s2 = np.einsum("...i,...i->...", s, s)
        spread = np.maximum(sums[..., 6] - s2 / self.window, 0.0)
        mag = np.sqrt(s2) / self.window - self.gravity_m_s2
        b = np.asarray(self._offset_w)
        rot = np.maximum(sums[..., 7] - 2.0 * np.einsum("...i,...i->...", b, sums[..., 3:6])
                         + self.window * np.einsum("...i,...i->...", b, b), 0.0)
        return self._k_a * (spread + self.window * mag * mag) + self._k_w * rot


def _batch_readings(batch_shape: tuple[int, ...], accel_b: object, gyro_b: object
                    ) -> tuple[np.ndarray, np.ndarray]:
    a = np.asarray(accel_b, dtype=float)
    w = np.asarray(gyro_b, dtype=float)
    expected = (*batch_shape, 3)
    if a.shape != expected or w.shape != expected:
        raise ValueError(f"readings must be {expected} (fixed by the first reading), "
                         f"got {a.shape} and {w.shape}")
    return a, w


class QuasiStaticDetector(_TrailingWindow):
    """Gravity as a tilt reference: over the trailing ``window`` readings, the mean specific force has
    the magnitude of gravity and nothing rotates.

    ``update(accel_b, gyro_b)`` (readings as for :class:`StationarityDetector`) returns True when
    ``| |a_bar| - g | < accel_tolerance_m_s2`` and every reading's ``|w_k| < rate_tolerance_rad_s``
    (the largest in the window below it), False until ``window`` readings have arrived.
    Per-reading vibration averages out in ``a_bar``: a vehicle at constant velocity, however bumpy,
    is quasi-static; so is one at rest (no ZUPT follows from this test, only a tilt reference).

    What the magnitude test cannot see: a horizontal acceleration ``a_h`` changes ``|a_bar|`` only by
    ``~a_h^2 / (2 g)``, so the test passes ``a_h`` up to ``sqrt(2 g tol)`` (0.99 m/s^2 for tol = 0.05
    m/s^2, 0.44 for 0.01), a tilt error of up to ``sqrt(2 tol / g)`` rad (5.7 deg, 2.6 deg). The rate
    test stops a turn (centripetal ``v |w|``) once ``|w|`` reaches its tolerance; a straight-line
    speed-up (a car) passes: give the tilt update a noise of that size, or add a test on the change
    of the odometry's speed. A vertical acceleration (bumps, lifts) enters ``|a_bar|`` in full.

    O(1) per reading: the running sums of ``a`` and ``w`` give the means, and the rate test is the
    count of readings in the window with ``|w_k|^2 >= tol^2`` (an integer, exact in floats: no
    monotonic deque is needed for "max below tol"; a non-finite rate counts as too large).
    ``max_rate_rad_s`` finds the largest rate itself, on demand. ``accel_error_m_s2`` is the last
    ``|a_bar| - g`` (signed, m/s^2; inf before a full window).

    Typical values: foot-mounted at 200 Hz, window 20 (0.1 s), accel 0.2 m/s^2, rate 0.5 rad/s (a
    planted foot still rolls at up to ~0.2 rad/s; on pyshoe trial 2017-11-22-11-22-03: 82 % of the
    readings slower than 0.05 m/s pass, none faster than 1 m/s; SHOE is the better test there).
    A car or a ground robot at 100 Hz: window 50 to 100 (0.5 to 1 s), accel 0.02 to 0.05 m/s^2
    (above the accelerometer bias and the gravity model's error, ~0.01), rate 0.02 to 0.05 rad/s
    (above the gyro bias plus ~4 noise stds, since the largest of W readings is tested).
    """

    _COLUMNS = 7  # a (3), w (3), [|w|^2 >= tol^2]

    def __init__(self, window: int, accel_tolerance_m_s2: float, rate_tolerance_rad_s: float,
                 gravity_m_s2: float = STANDARD_GRAVITY_M_S2) -> None:
        self.accel_tolerance_m_s2 = _positive("accel_tolerance_m_s2", accel_tolerance_m_s2)
        self.rate_tolerance_rad_s = _positive("rate_tolerance_rad_s", rate_tolerance_rad_s)
        self.gravity_m_s2 = _positive("gravity_m_s2", gravity_m_s2)
        self._rate2 = self.rate_tolerance_rad_s**2
        super().__init__(window)

    def reset(self) -> None:
        super().reset()
        self.accel_error_m_s2: float | np.ndarray = math.inf

    def update(self, accel_b: object, gyro_b: object) -> bool | np.ndarray:
        """Add one reading; whether the trailing window is quasi-static (see the class docstring)."""
        if self.batch_shape == ():
            a = _floats(accel_b)
            wx, wy, wz = w = _floats(gyro_b)
            fast = 0.0 if wx * wx + wy * wy + wz * wz < self._rate2 else 1.0
            sums = self._push((*a, *w, fast))
            if self._filled < self.window:
                return False
            error = math.hypot(sums[0], sums[1], sums[2]) / self.window - self.gravity_m_s2
            if not math.isfinite(error + sums[3] + sums[4] + sums[5]):   # the gyro sums feed mean_gyro_b
                sums = self._resum()
                error = math.hypot(sums[0], sums[1], sums[2]) / self.window - self.gravity_m_s2
            self.accel_error_m_s2 = error
            decision = abs(error) < self.accel_tolerance_m_s2 and sums[6] < 0.5
            self._count(decision)
            return decision
        return self._update_other(accel_b, gyro_b)

    def _batch_row(self, a: np.ndarray, w: np.ndarray) -> np.ndarray:
        fast = ~(np.einsum("...i,...i->...", w, w) < self._rate2)
        return np.concatenate((a, w, fast[..., None]), axis=-1)

    def _batch_decision(self, sums: np.ndarray) -> np.ndarray:
        error = np.linalg.norm(sums[..., :3], axis=-1) / self.window - self.gravity_m_s2
        if not np.isfinite(error + sums[..., 3:6].sum(axis=-1)).all():
            sums = self._resum()
            error = np.linalg.norm(sums[..., :3], axis=-1) / self.window - self.gravity_m_s2
        self.accel_error_m_s2 = error
        return (np.abs(error) < self.accel_tolerance_m_s2) & (sums[..., 6] < 0.5)

    @property
    def max_rate_rad_s(self) -> float | np.ndarray | None:
        """The largest ``|w_k|`` (rad/s) in the window, computed from the buffer (O(window)); None
        before the first reading."""
        if self.batch_shape is None or self._filled == 0:
            return None
        rates = np.linalg.norm(self._rows_array()[..., 3:6], axis=-1).max(axis=0)
        return float(rates) if self.batch_shape == () else rates
