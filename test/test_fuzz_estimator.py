"""Property-based fuzzing of ``Estimator.step``: whatever arrives, the filter stays sane.

Invariants after every call: no exception escapes; the state is finite; the covariance is
symmetric and positive definite; the attitude quaternion has unit norm within 1e-9; every
refused reading is counted under a reason and leaves the state untouched.

Profiles: the default runs a third of its 1500 examples per test in the normal suite (500 each: each
example builds its filter and draws up to 25 readings of six floats, and a third of them keeps the module's
time down); ``HYPOTHESIS_PROFILE=nightly`` runs its full 50 000 each (see test/conftest.py,
test/fuzz_budget.py).
"""

import math

import numpy as np
from fuzz_budget import suite_examples
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from param_helpers import FILTERS

from sins_ukf_core.config import EstimatorConfig
from sins_ukf_core.estimator import REJECTION_REASONS, Estimator

ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True, width=64)
# Mostly plausible readings, with the full float range mixed in.
AXIS = st.one_of(st.floats(-30.0, 30.0), ANY_FLOAT, st.sampled_from([0.0, -0.0, 1e300, -1e300, 5e-324]))
VECTOR = st.lists(AXIS, min_size=3, max_size=3)
STAMP_STEP = st.one_of(
    st.floats(1e-4, 0.05),                      # normal
    st.sampled_from([0.0, -0.01, -1e3, 3600.0, 1e9, math.nan, math.inf, -math.inf]),  # repeat, back, jumps
    st.floats(-1e12, 1e12, allow_nan=False),
)
READING = st.tuples(STAMP_STEP, VECTOR, VECTOR, st.booleans())
COVARIANCE = st.one_of(st.none(),
                       st.lists(st.one_of(st.floats(-1.0, 1.0), ANY_FLOAT), min_size=6, max_size=6))


def check_invariants(est: Estimator) -> None:
    if not est.initialised:
        return
    assert np.isfinite(est.x).all()
    p = est.p
    assert np.isfinite(p).all()
    np.testing.assert_array_equal(p, p.T)
    assert np.linalg.eigvalsh(p).min() > 0.0
    assert abs(np.linalg.norm(est.x[est.model.layout.state.q_eb]) - 1.0) < 1e-9


def run_sequence(config: EstimatorConfig, readings, covariances) -> None:
    est = Estimator(config)
    t = 100.0
    for (step, accel, gyro, absolute_zero), diag in zip(readings, covariances, strict=False):
        t = 0.0 if absolute_zero else t + step
        r = None if diag is None else np.diag(diag)
        before = (None if est.x is None else est.x.copy(), None if est.p is None else est.p.copy(), est.t)
        counted = sum(est.counters[reason] for reason in REJECTION_REASONS)
        result = est.step(t, accel, gyro, r)
        if result.status == "rejected":
            assert result.reason in REJECTION_REASONS
            assert sum(est.counters[reason] for reason in REJECTION_REASONS) == counted + 1
            if before[0] is not None:
                np.testing.assert_array_equal(est.x, before[0])
                np.testing.assert_array_equal(est.p, before[1])
            assert est.t == before[2]
        check_invariants(est)


FUZZ_SETTINGS = settings(deadline=None, suppress_health_check=[HealthCheck.too_slow],
                         max_examples=suite_examples(3))


# Every filter: the IMU as the mechanization's input (15, 21 states) or as measurements (16, 28),
# the 28-state one with and without the IMU update of its sensor errors.
FILTER = st.sampled_from(FILTERS)


@FUZZ_SETTINGS
@given(readings=st.lists(READING, min_size=1, max_size=25), covariances=st.lists(COVARIANCE, max_size=25),
       filter_=FILTER, from_imu=st.booleans(), attitude=st.sampled_from(["multiplicative", "additive"]))
def test_step_survives_anything(readings, covariances, filter_, from_imu, attitude):
    run_sequence(EstimatorConfig(**filter_, sensor_errors_from_imu=from_imu, attitude=attitude), readings,
                 covariances + [None] * (len(readings) - len(covariances)))


@FUZZ_SETTINGS
@given(readings=st.lists(READING, min_size=1, max_size=25),
       init_mode=st.sampled_from(["explicit", "static_levelling"]), filter_=FILTER)
def test_levelling_and_gaps_survive_anything(readings, init_mode, filter_):
    config = EstimatorConfig(**filter_, init_mode=init_mode, levelling_samples=3, max_step_s=0.01,
                             max_gap_s=0.5)
    run_sequence(config, readings, [None] * len(readings))
