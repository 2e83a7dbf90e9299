"""Property-based fuzzing of the aiding path: ``Estimator.fuse`` amid ``Estimator.step``, whatever arrives.

The issue's item 4: never a NaN, P always symmetric positive definite, the state untouched by a
refused update, fuzzed like ``Estimator.step`` (test/test_fuzz_estimator.py). A sequence interleaves
IMU readings (mostly plausible, sometimes garbage) with observations of every sensor
(``est.aiding``'s builders and ``Observation`` objects built directly), stamped at the newest
reading, ahead of it (pending), behind it inside the history (late: replayed), far behind
(too_old), far ahead (too_new) or not at all (NaN, inf), with plausible or garbage values and
covariances; every filter of ``FILTERS``, both attitude treatments, the GNSS, wheel and IMU lever
arms nonzero, the gates on (and off: ``gating_probability``, ``wheel_`` and
``constraint_gating_probability``) recovering after 0, 0.05 or 10 s, the self-aiding (ZUPT, ZARU,
gravity tilt, NHC) on in some examples, the start from the configuration or from the first fix, the
heading from the course or not.

Invariants after every call (step or fuse):

- no exception escapes;
- once initialised: the state and covariance finite, with the model's shapes; ``P`` exactly
  symmetric and positive definite; the attitude quaternion of unit norm within 1e-9;
- a refused fuse (``rejected``) is counted once under its reason and leaves ``x``, ``P`` and the
  stamp bitwise as they were; so does a ``pending`` one (it waits for the IMU) and a ``gated`` one.
  A gate refusal never changes ``(x, P)``: ``Gate.apply`` returns them as they came
  (``SigmaPointFilter.correct`` with ``accept`` false), also when a recovery was tried and no
  explaining error was found, and the reading's interval is split only where an update is made, so
  a refused one leaves the state as if it had not come. The covariance is widened on purpose only
  when the sensor *recovers*, and that update is then applied and reported ``recovered``, not
  ``gated``. One exception, by design: a late gated observation starts its sensor's disagreement at
  its own stamp, and a later observation of the same sensor that the replay applies again is then
  judged as in-order arrival would have judged it, which may differ from the first time; and with
  ``heading_from_course`` the first fast GNSS velocity turns the heading whatever its update does
  (``Estimator._fuse_aligning``); those two are not held to it (a refusal is);
- each fuse's status is the one its counters record: ``received`` and exactly one of the refusals,
  ``pending``, or the gate's outcome (``applied``, ``gated``, ``recovered``; plus ``applied_late``
  for one applied at a replayed stamp), nothing else, no other sensor's;
- the accounting of every sensor the test feeds: ``received`` = the refusals (``AIDING_REFUSALS``)
  + the gate's decisions (``applied``, ``gated``, ``recovered``) + the observations still waiting
  (``timeline.pending``). ``applied_late`` counts a subset of the decisions, ``pending`` the arrivals
  in the waiting list (each decided later), ``substituted`` the default covariances given when an
  observation is built; so none of them is a term of the sum. No observation is lost: once a
  reading is accepted, nothing stamped at or before it is still waiting.

Profiles: the default runs 300 examples over the file in the normal suite (about 10 s when it passes);
``HYPOTHESIS_PROFILE=nightly`` 10 000 (see test/conftest.py), reporting every distinct failure.
"""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from param_helpers import FILTERS

from sins_ukf_core.config import EstimatorConfig
from sins_ukf_core.constants import DEG
from sins_ukf_core.estimator import REJECTION_REASONS, Estimator
from sins_ukf_core.gate import AIDING_OUTCOMES, AIDING_REFUSALS
from sins_ukf_core.measurements import Observation
from sins_ukf_core.measurements.base import velocity_e

LAT0_DEG, LON0_DEG, H0_M = 55.0, 37.0, 200.0
"""The configuration's start point (its defaults): plausible fixes are near it."""
M_PER_RAD = 6.37e6
DECISIONS = ("applied", "gated", "recovered", "aligned", "not_for_this_filter")
"""The gate's outcomes for an observation it judged (``AIDING_OUTCOMES`` has them, with the others)."""
assert set(DECISIONS) <= set(AIDING_OUTCOMES)
STATUSES = ("rejected", "pending", *DECISIONS)
"""``FuseResult.status`` as its docstring lists them."""

ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True, width=64)
SPECIAL_FLOAT = st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, 5e-324, 0.0])
# --- IMU readings: mostly a still or gently moving IMU (gravity up), sometimes anything -----------
GARBAGE_AXIS = st.one_of(st.floats(-30.0, 30.0), ANY_FLOAT, SPECIAL_FLOAT)
GARBAGE_VECTOR = st.lists(GARBAGE_AXIS, min_size=3, max_size=3)
STILL_ACCEL = st.tuples(st.floats(-0.05, 0.05), st.floats(-0.05, 0.05), st.floats(9.76, 9.86))
MOVING_ACCEL = st.tuples(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0), st.floats(7.0, 12.0))
STILL_GYRO = st.lists(st.floats(-0.005, 0.005), min_size=3, max_size=3)
MOVING_GYRO = st.lists(st.floats(-0.5, 0.5), min_size=3, max_size=3)
ACCEL = st.one_of(STILL_ACCEL, STILL_ACCEL, MOVING_ACCEL, GARBAGE_VECTOR)
GYRO = st.one_of(STILL_GYRO, STILL_GYRO, MOVING_GYRO, GARBAGE_VECTOR)
IMU_DT = st.one_of(
    st.sampled_from([0.01, 0.01, 0.005, 0.02]),                               # the IMU's rate
    st.floats(1e-4, 0.3),                                                     # irregular
    st.sampled_from([0.0, -0.01, 0.7, 1.5, -1e3, 1e9, math.nan, math.inf]),   # repeat, back, gaps
)
REPEAT = st.sampled_from([1, 1, 1, 1, 3, 12])
IMU_OP = st.tuples(st.just("imu"), IMU_DT, ACCEL, GYRO, REPEAT)

# --- observations -----------------------------------------------------------------------------
STAMP = st.one_of(
    st.tuples(st.sampled_from(["now", "now", "ahead", "late", "late", "on_reading", "too_old", "too_new",
                               "far_ahead"]), st.floats(1e-6, 1.0)),
    st.tuples(st.just("absolute"), st.one_of(SPECIAL_FLOAT, ANY_FLOAT)),
)
# Offsets from a plausible value in the measurement's unit: noise, an outlier, or anything.
OFFSET = st.one_of(st.floats(-2.0, 2.0), st.floats(-2.0, 2.0), st.sampled_from([80.0, -500.0]),
                   SPECIAL_FLOAT, ANY_FLOAT)
COVARIANCE_KINDS = ("zero", "tiny", "huge", "negative", "nan", "inf", "upper_only", "nonsymmetric",
                    "indefinite", "wrong_size", "correlated", "scalar", "vector")


def special_covariance(kind: str, n: int) -> np.ndarray:
    eye = np.eye(n)
    upper = np.triu(np.ones((n, n)), 1)
    return {
        "zero": np.zeros((n, n)), "tiny": 1e-300 * eye, "huge": 1e300 * eye, "negative": -eye,
        "nan": np.full((n, n), math.nan), "inf": np.where(eye > 0.0, math.inf, 0.0),
        # Cholesky reads the lower triangle only: these two pass it and are not symmetric.
        "upper_only": eye + 5.0 * upper, "nonsymmetric": 0.5 * eye + 0.3 * upper - 0.1 * upper.T,
        "indefinite": eye - 2.0 * np.ones((n, n)),
        "wrong_size": np.eye(n + 1), "correlated": 0.2 * eye + 0.1 * np.ones((n, n)),
        "scalar": np.array(0.5), "vector": np.full(n, 0.5),
    }[kind]


def covariance(n: int) -> st.SearchStrategy:
    plausible = st.lists(st.floats(1e-4, 10.0), min_size=n, max_size=n).map(np.diag)
    special = st.sampled_from(COVARIANCE_KINDS).map(lambda kind: special_covariance(kind, n))
    anything = st.lists(st.one_of(st.floats(-1.0, 1.0), ANY_FLOAT), min_size=n * n, max_size=n * n).map(
        lambda values: np.reshape(values, (n, n)))
    return st.one_of(st.none(), plausible, plausible, special, anything)


STD = st.one_of(st.none(), st.floats(1e-3, 1.0), SPECIAL_FLOAT, st.sampled_from([-0.1, 1e-200, 1e200]))
AXES = st.sampled_from([(0, 1, 2), (0,), (1, 2), (0, 2)])
FIX_OP = st.tuples(st.just("fix"), STAMP, st.lists(OFFSET, min_size=3, max_size=3), covariance(3))
VELOCITY_OP = st.tuples(st.just("velocity_enu"), STAMP,
                        st.one_of(st.lists(OFFSET, min_size=3, max_size=3),
                                  st.tuples(st.floats(3.5, 8.0), st.floats(-8.0, 8.0), st.floats(-0.1, 0.1))),
                        st.lists(OFFSET, min_size=2, max_size=2), covariance(3))
# The velocity mostly of the axes' length, sometimes not (the builder takes both).
WHEEL_VELOCITY_OP = st.tuples(st.just("wheel_velocity"), STAMP, AXES,
                              st.lists(OFFSET, min_size=3, max_size=3), st.sampled_from([0, 0, 0, 1, -1]),
                              st.one_of(covariance(1), covariance(2), covariance(3)))
WHEEL_SPEED_OP = st.tuples(st.just("wheel_speed"), STAMP, OFFSET, STD)
NHC_OP = st.tuples(st.just("non_holonomic"), STAMP)
HEADING_OP = st.tuples(st.just("heading"), STAMP, OFFSET, st.lists(OFFSET, min_size=2, max_size=2), STD)
# Observations built directly: any shape of y and r, a prediction of the right or a wrong size.
Y_SHAPES = ((3,), (3,), (2,), (1,), (4,), (), (0,), (7,), (2, 3), (1, 3), (3, 1))
R_KINDS = ("matching", "matching", "eye3", "batch", "lists", "nonsymmetric", "tiny")
PREDICTS = ("velocity", "velocity", "velocity_xy", "nan", "inf")
WHERE = st.sampled_from([None, None, True, False])
DIRECT_OP = st.tuples(st.just("direct"), STAMP, st.sampled_from(Y_SHAPES), st.sampled_from(R_KINDS),
                      st.sampled_from(PREDICTS), WHERE, OFFSET)
OBSERVATION_OP = st.one_of(FIX_OP, VELOCITY_OP, WHEEL_VELOCITY_OP, WHEEL_SPEED_OP, NHC_OP, HEADING_OP,
                           DIRECT_OP)
OP = st.one_of(IMU_OP, IMU_OP, IMU_OP, OBSERVATION_OP, OBSERVATION_OP)

SELF_AIDING = ("zupt_enabled", "zaru_enabled", "gravity_tilt_enabled", "nhc_enabled")
CONFIG_KEYS = {
    "filter_": st.sampled_from(FILTERS),
    "attitude": st.sampled_from(["multiplicative", "additive"]),
    "sensor_errors_from_imu": st.booleans(),
    "gating_probability": st.sampled_from([0.9995, 0.9995, 0.99, 1.0]),
    "wheel_gating_probability": st.sampled_from([0.9995, 1.0]),
    "constraint_gating_probability": st.sampled_from([1.0, 0.9995]),
    "gate_recovery_s": st.sampled_from([10.0, 0.05, 0.0]),
    "history_s": st.sampled_from([1.0, 1.0, 0.3, 0.0]),
    "self_aiding": st.sets(st.sampled_from(SELF_AIDING)),
    "heading_from_course": st.booleans(),
    "start": st.sampled_from([("config", "config"), ("config", "config"), ("first_fix", "first_fix"),
                              ("config", "first_fix")]),
}
CONFIG = st.fixed_dictionaries(CONFIG_KEYS)


def make_config(c: dict) -> EstimatorConfig:
    init_position, datum = c["start"]
    return EstimatorConfig(
        **c["filter_"], attitude=c["attitude"], sensor_errors_from_imu=c["sensor_errors_from_imu"],
        gating_probability=c["gating_probability"], wheel_gating_probability=c["wheel_gating_probability"],
        constraint_gating_probability=c["constraint_gating_probability"],
        gate_recovery_s=c["gate_recovery_s"],
        history_s=c["history_s"], heading_from_course=c["heading_from_course"], course_min_speed_m_s=3.0,
        init_position=init_position, datum=datum,
        imu_lever_arm_m=[0.1, 0.0, 0.05], gnss_lever_arm_m=[0.6, -0.3, 1.2],
        wheel_lever_arm_m=[-1.1, 0.0, -0.3],
        **{key: key in c["self_aiding"] for key in SELF_AIDING},
        stationary_window=3, gravity_tilt_interval_s=0.02, gravity_tilt_accel_tolerance_m_s2=0.5,
        nhc_interval_s=0.02)


# --- the invariants ---------------------------------------------------------------------------
def check_invariants(est: Estimator) -> None:
    if not est.initialised:
        return
    n, m = est.model.layout.state_dim, est.model.error_dim
    assert est.x.shape == (n,) and est.p.shape == (m, m), (est.x.shape, est.p.shape)
    assert np.isfinite(est.x).all()
    p = est.p
    assert np.isfinite(p).all()
    np.testing.assert_array_equal(p, p.T)
    assert np.linalg.eigvalsh(p).min() > 0.0, np.linalg.eigvalsh(p).min()
    assert abs(np.linalg.norm(est.x[est.model.layout.state.q_eb]) - 1.0) < 1e-9


def check_accounting(est: Estimator, sensors: set[str]) -> None:
    """received = refusals + the gate's decisions + still waiting, for every sensor the test feeds."""
    for sensor in sensors:
        counts = est.aiding_counters[sensor]
        waiting = sum(obs.sensor == sensor for obs in est.timeline.pending)
        refused = sum(counts[reason] for reason in AIDING_REFUSALS)
        decided = sum(counts[outcome] for outcome in DECISIONS)
        assert counts["received"] == refused + decided + waiting, (sensor, dict(counts), waiting)
        assert counts["applied_late"] <= decided


def snapshot(est: Estimator) -> tuple:
    return (None if est.x is None else est.x.copy(), None if est.p is None else est.p.copy(), est.t)


def assert_unchanged(est: Estimator, before: tuple) -> None:
    x, p, t = before
    if x is None:
        assert est.x is None
    else:
        np.testing.assert_array_equal(est.x, x)
        np.testing.assert_array_equal(est.p, p)
    assert est.t == t


def all_counts(est: Estimator) -> dict[str, Counter]:
    return {sensor: Counter(counts) for sensor, counts in est.aiding_counters.items()}


# --- the runner -------------------------------------------------------------------------------
class Run:
    """One estimator fed a sequence of operations, every call checked."""

    def __init__(self, config: EstimatorConfig) -> None:
        self.est = Estimator(config)
        self.clock = 100.0
        self.readings: list[float] = []
        self.sensors: set[str] = set()
        self_aided = {"zupt_enabled": ("zero_velocity",), "zaru_enabled": ("zero_angular_rate",),
                      "gravity_tilt_enabled": ("gravity_tilt",), "nhc_enabled": ("non_holonomic",)}
        # The readings' own aiding is counted under its sensor without a `received`: a sensor the
        # test also feeds is left out of the accounting when it is on.
        self.self_aided = {name for key, names in self_aided.items() if getattr(config, key)
                           for name in names}

    def steps(self, dt: float, accel, gyro, repeat: int) -> None:
        for _ in range(repeat):
            self.step(dt, accel, gyro)

    def step(self, dt: float, accel, gyro) -> None:
        est = self.est
        t = self.clock + dt
        if math.isfinite(t):
            self.clock = t
        before = snapshot(est)
        counted = sum(est.counters[reason] for reason in REJECTION_REASONS)
        received = {sensor: counts["received"] for sensor, counts in est.aiding_counters.items()}
        result = est.step(t, accel, gyro)
        if result.status == "rejected":
            assert result.reason in REJECTION_REASONS
            assert sum(est.counters[reason] for reason in REJECTION_REASONS) == counted + 1
            assert_unchanged(est, before)
        elif est.initialised:
            self.readings.append(est.t)
            # No observation is lost: what the reading passed has been taken off the waiting list.
            assert all(obs.t > est.t for obs in est.timeline.pending), (
                est.t, [obs.t for obs in est.timeline.pending])
        assert {s: c["received"] for s, c in est.aiding_counters.items() if c["received"]} == {
            s: n for s, n in received.items() if n}
        self.check()

    def stamp(self, kind: str, u: float) -> float:
        est, c = self.est, self.est.config
        now = est.t if est.t is not None else self.clock
        wait_s = max(c.history_s, c.max_gap_s)
        if kind == "absolute":
            return u
        if kind == "on_reading" and self.readings:
            return self.readings[min(int(u * len(self.readings)), len(self.readings) - 1)]
        return {"now": now, "on_reading": now, "ahead": now + u * 0.05, "far_ahead": now + u * wait_s,
                "late": now - u * c.history_s, "too_old": now - c.history_s - 1e-3 - u * 100.0,
                "too_new": now + wait_s + 1e-3 + u * 1e6}[kind]

    def build(self, op: tuple) -> tuple[Observation, bool]:
        """The observation of an operation, and whether it was built with the default covariance."""
        aiding, kind = self.est.aiding, op[0]
        t = self.stamp(*op[1])
        if kind == "fix":
            _, _, (de, dn, du), cov = op
            lat = LAT0_DEG * DEG + dn / M_PER_RAD
            lon = LON0_DEG * DEG + de / (M_PER_RAD * math.cos(LAT0_DEG * DEG))
            return aiding.fix(t, lat, lon, H0_M + du, cov), cov is None
        if kind == "velocity_enu":
            _, _, v, (dlat, dlon), cov = op
            return aiding.velocity_enu(t, np.array(v), LAT0_DEG * DEG + dlat / M_PER_RAD,
                                       LON0_DEG * DEG + dlon / M_PER_RAD, cov), cov is None
        if kind == "wheel_velocity":
            _, _, axes, v, extra, cov = op
            return aiding.wheel_velocity(t, np.array(v[:max(1, len(axes) + extra)]), cov, axes), cov is None
        if kind == "wheel_speed":
            _, _, speed, std = op
            return aiding.wheel_speed(t, speed, std), std is None
        if kind == "non_holonomic":
            return aiding.non_holonomic(t), False
        if kind == "heading":
            _, _, yaw, (dlat, dlon), std = op
            return aiding.heading(t, self.est.config.initial_rpy_deg[2] * DEG + 0.05 * yaw,
                                  LAT0_DEG * DEG + dlat / M_PER_RAD, LON0_DEG * DEG + dlon / M_PER_RAD,
                                  std), std is None
        return direct_observation(t, *op[2:]), False

    def fuse(self, op: tuple) -> None:
        est = self.est
        substituted = Counter({s: c["substituted"] for s, c in est.aiding_counters.items()})
        try:
            obs, defaulted = self.build(op)
        except ValueError as error:
            # A builder's documented refusal of inconsistent input (wheel_velocity's components and
            # axes): a clear error before anything is counted or changed.
            assert "wheel velocity" in str(error), error
            assert_unchanged(est, snapshot(est))
            return
        # The default covariance is counted once, where it is given.
        after = Counter({s: c["substituted"] for s, c in est.aiding_counters.items()})
        assert after - substituted == (Counter({obs.sensor: 1}) if defaulted else Counter())
        if obs.sensor not in self.self_aided:
            self.sensors.add(obs.sensor)
        before, counts = snapshot(est), all_counts(est)
        late = est.t is not None and obs.t < est.t
        # Observations of the same sensor at or after this one's stamp, that a replay applies again.
        rejudged = late and any(aid.sensor == obs.sensor and aid.t >= obs.t
                                for step in est.timeline.steps for aid in step.aids)
        aligned = est.startup.heading_aligned
        result = est.fuse(obs)
        # heading_from_course: the first fast GNSS velocity turns the heading to its course whatever
        # its own update then does, gated or pending included (Estimator._fuse_aligning); a refusal
        # is still held to the state untouched.
        turned = est.startup.heading_aligned and not aligned
        assert result.status in STATUSES, result
        expected = Counter({"received": 1})
        if result.status == "rejected":
            assert result.reason in AIDING_REFUSALS
            expected[result.reason] += 1
            assert_unchanged(est, before)
        elif result.status == "pending":
            expected["pending"] += 1
            if not turned:
                assert_unchanged(est, before)
        else:
            assert result.reason is None
            expected[result.status] += 1
            if late and result.status in ("applied", "recovered"):
                expected["applied_late"] += 1
            if result.status == "gated" and not (rejudged or turned):
                # As if it had not come (module docstring above).
                assert_unchanged(est, before)
            assert est.t == before[2]
        changed = {s: c - counts.get(s, Counter()) for s, c in all_counts(est).items()}
        assert changed.pop(obs.sensor) == expected, (result, changed)
        assert not any(changed.values()), changed
        self.check()

    def check(self) -> None:
        check_invariants(self.est)
        check_accounting(self.est, self.sensors)

    def run(self, ops) -> None:
        for op in ops:
            if op[0] == "imu":
                self.steps(*op[1:])
            else:
                self.fuse(op)


def direct_observation(t: float, y_shape: tuple[int, ...], r_kind: str, predict: str, where, offset: float):
    """An ``Observation`` built by hand: a velocity-like measurement of any shape."""
    y = np.full(y_shape, 0.01 * offset)
    size = y_shape[-1] if y_shape else 1
    r = {
        "matching": 0.1 * np.eye(size) * np.ones(y_shape[:-1] + (1, 1)),
        "eye3": 0.1 * np.eye(3), "batch": 0.1 * np.ones((2, 1, 1)) * np.eye(size),
        "lists": (0.1 * np.eye(size)).tolist(),
        "nonsymmetric": np.eye(size) + 3.0 * np.triu(np.ones((size, size)), 1),
        "tiny": 1e-300 * np.eye(size),
    }[r_kind]
    predicts = {
        "velocity": velocity_e, "velocity_xy": lambda nav, rows: velocity_e(nav, rows)[..., :2],
        "nan": lambda nav, rows: velocity_e(nav, rows) * math.nan,
        "inf": lambda nav, rows: velocity_e(nav, rows) + math.inf,
    }
    return Observation("direct", t, y, r, predicts[predict], None if where is None else np.array(where))


# Examples per test: a share of the profile's (default 1500: 300 over this file; nightly 50 000: 10 000).
SHARE = settings.default.max_examples
# One failure shrunk per test: shrinking a dozen distinct ones at once takes Hypothesis its five-minute
# cap per test, which no suite can afford (the nightly profile reports them all).
FUZZ = {"deadline": None, "suppress_health_check": [HealthCheck.too_slow, HealthCheck.data_too_large],
        "report_multiple_bugs": SHARE > 1500}


@settings(max_examples=max(10, SHARE // 12), **FUZZ)
@given(config=CONFIG, ops=st.lists(OP, min_size=1, max_size=40))
def test_aiding_survives_anything(config, ops):
    """Every sensor's observations (plausible and garbage values and covariances) at every kind of
    stamp, amid readings plausible and garbage, gaps and restarts, on every filter."""
    Run(make_config(config)).run(ops)


STEADY_IMU_OP = st.tuples(st.just("imu"), st.sampled_from([0.01, 0.02, 0.005]),
                          st.one_of(STILL_ACCEL, MOVING_ACCEL), st.one_of(STILL_GYRO, MOVING_GYRO), REPEAT)
WARM_UP = ("imu", 0.01, (0.0, 0.0, 9.81), (0.0, 0.0, 0.0))


@settings(max_examples=max(10, SHARE // 20), **FUZZ)
@given(config=CONFIG, warm_up=st.integers(1, 20),
       ops=st.lists(st.one_of(STEADY_IMU_OP, DIRECT_OP, DIRECT_OP, FIX_OP, WHEEL_SPEED_OP), min_size=1,
                    max_size=30))
def test_direct_observations_of_any_shape(config, warm_up, ops):
    """Observations built by hand (any ``y`` and ``r`` shape, a prediction of the wrong size or not
    finite, ``where`` set) on a filter that runs steadily: refused with a reason or applied as their
    counters say, never a crash, never a state of another shape."""
    Run(make_config({**config, "start": ("config", "config")})).run([(*WARM_UP, warm_up), *ops])


# The readings' own aiding on plausible motion: stances, slow and fast turns, accelerations held for
# a while, with GNSS, wheel and heading observations now and then (plausible values, near stamps).
TURN_GYRO = st.tuples(st.floats(-0.01, 0.01), st.floats(-0.01, 0.01),
                      st.one_of(st.sampled_from([0.05, -0.2]), st.floats(-0.5, 0.5)))
MOTION_OP = st.tuples(st.just("imu"), st.sampled_from([0.01, 0.005]), st.one_of(STILL_ACCEL, MOVING_ACCEL),
                      st.one_of(STILL_GYRO, TURN_GYRO), st.sampled_from([1, 5, 20, 60]))
NEAR_STAMP = st.tuples(st.sampled_from(["now", "now", "ahead", "late"]), st.floats(1e-6, 1.0))
SMALL = st.floats(-1.0, 1.0)
PLAUSIBLE_OP = st.one_of(
    st.tuples(st.just("fix"), NEAR_STAMP, st.lists(SMALL, min_size=3, max_size=3), st.none()),
    st.tuples(st.just("wheel_speed"), NEAR_STAMP, SMALL, st.none()),
    st.tuples(st.just("velocity_enu"), NEAR_STAMP, st.lists(SMALL, min_size=3, max_size=3),
              st.lists(SMALL, min_size=2, max_size=2), st.none()),
    st.tuples(st.just("heading"), NEAR_STAMP, SMALL, st.lists(SMALL, min_size=2, max_size=2), st.none()),
)
# Gated mostly, and recovering soon: a recovery after 10 s is out of reach of a short sequence.
SELF_AIDED_CONFIG = st.fixed_dictionaries({
    **CONFIG_KEYS, "self_aiding": st.sets(st.sampled_from(SELF_AIDING), min_size=1),
    "constraint_gating_probability": st.sampled_from([0.9995, 0.9995, 1.0]),
    "gate_recovery_s": st.sampled_from([0.0, 0.05, 0.05, 10.0]), "start": st.just(("config", "config"))})


@settings(max_examples=max(10, SHARE // 15), **FUZZ)
@given(config=SELF_AIDED_CONFIG,
       ops=st.lists(st.one_of(MOTION_OP, MOTION_OP, PLAUSIBLE_OP), min_size=1, max_size=12))
def test_self_aiding_on_plausible_motion(config, ops):
    """Zero velocity, zero rate, gravity tilt and the vehicle constraint (each on in some examples,
    gated or not, recovering after 0, 0.05 or 10 s) through plausible motion: the invariants hold
    for the readings' own aiding as for a user's."""
    Run(make_config(config)).run([(*WARM_UP, 3), *ops])
