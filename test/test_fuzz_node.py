"""Property-based fuzzing of the node's side: message conversion and per-message logic.

Targets (all plain Python, no ROS graph): ``conversions.imu_reading_from_msg``,
``EstimatorRunner.process`` / ``process_reading`` (what the estimator node and ``process_bag``
run per message), ``conversions.odometry_fields`` / ``navsatfix_fields`` on arbitrary
solutions, ``EstimatorRunner.check_changes`` / ``set_pose`` with arbitrary values, and the aiding
messages amid the IMU stream (``process_input`` of ``fix``, ``gnss_velocity``,
``wheel_odometry``: NaN and absurd fixes, fixes 10 km off, stamps back on one sensor, zero,
an hour off, covariances of -1, zeros or anything with any covariance type, NO_FIX and undefined
statuses, odometry in frames that are not the odometer's or measuring nothing).

Inputs: any float (NaN, +-Inf, subnormals, 1e300), stamps that repeat, go backwards, jump by
hours, are zero or carry a nanosec >= 1e9; all-zero messages; covariance arrays with -1, zeros,
negatives, NaN, or the wrong length. Invariants after every call: no exception escapes (a
documented ``ValueError`` of ``set_pose`` / ``odometry_fields`` excepted), nothing non-finite
in any output, output covariances exactly symmetric and PSD, every message either processed
or rejected with a reason and counted, or held as a suspected clock jump until a later message
decides (received = processed + rejected + held).

Profiles as the core's fuzz test (test/conftest.py): default 1500 examples per test (the message
sequences, the odometry fields and set_pose a third of that in the normal suite, 50 000 nightly:
test/fuzz_budget.py; the orientation and the aiding ones a third in either profile),
``HYPOTHESIS_PROFILE=nightly`` 50 000. The configurations keep
``max_gap_s / max_step_s`` small: a gap just under ``max_gap_s`` is sub-stepped, and the node
refuses pairs above ``MAX_SUBSTEPS_PER_GAP`` (a 3600 s gap at 0.01 s held one message 64 s).
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from fuzz_budget import suite_examples
from hypothesis import HealthCheck, event, example, given, settings
from hypothesis import strategies as st
from param_helpers import FILTERS
from sensor_msgs.msg import Imu

from sins_ukf_core.config import EstimatorConfig
from sins_ukf_core.gate import AIDING_REFUSALS
from sins_ukf_core.linalg import nearest_positive_semidefinite
from sins_ukf_ros import conversions as cv
from sins_ukf_ros import inputs
from sins_ukf_ros.aiding_conversions import AIDING_INPUT_REFUSALS
from sins_ukf_ros.params import NodeOptions
from sins_ukf_ros.runner import (
    ALL_REJECTION_REASONS,
    EstimatorRunner,
)

FAST = settings(deadline=None, suppress_health_check=[HealthCheck.too_slow])
# Inputs near the float maximum overflow in intermediate numpy operations on purpose; the
# invariants below judge the outcome, the warnings would only bury the report.
pytestmark = pytest.mark.filterwarnings("ignore::RuntimeWarning")

ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True, width=64)
SPECIAL = st.sampled_from([0.0, -0.0, math.nan, math.inf, -math.inf, 1e300, -1e300, 5e-324, -1.0, 1e-300])
AXIS = st.one_of(st.floats(-30.0, 30.0), ANY_FLOAT, SPECIAL)
ACCEL = st.one_of(st.tuples(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0), st.floats(6.0, 13.0)),
                  st.tuples(AXIS, AXIS, AXIS), st.just((0.0, 0.0, 0.0)))
GYRO = st.one_of(st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), st.floats(-0.5, 0.5)),
                 st.tuples(AXIS, AXIS, AXIS), st.just((0.0, 0.0, 0.0)))
COV_ENTRY = st.one_of(st.floats(-1.0, 1.0), ANY_FLOAT, st.sampled_from([-1.0, 0.0, -0.5, 1e-4, math.nan]))
COVARIANCE = st.one_of(
    st.just([0.0] * 9),                                    # unknown (REP 145)
    st.just([-1.0] + [0.0] * 8),                           # absent
    st.floats(1e-8, 1.0).map(lambda v: [v, 0, 0, 0, v, 0, 0, 0, v]),  # a plausible diagonal
    st.lists(COV_ENTRY, min_size=9, max_size=9),           # anything
    st.lists(COV_ENTRY, min_size=0, max_size=12),          # the wrong length too (a malformed bag)
)
NS = 1_000_000_000
STAMP_STEP_NS = st.one_of(
    st.integers(1_000_000, 50_000_000),                    # normal, 1..50 ms
    st.sampled_from([0, -1, -10_000_000, -3600 * NS, 3600 * NS, 7 * 3600 * NS, 1, 2 * NS]),
    st.integers(-10**12, 10**13),
)
HOSTILE_STEP = st.tuples(STAMP_STEP_NS, ACCEL, GYRO, COVARIANCE, COVARIANCE,
                         st.sampled_from(["imu_link"] * 8 + ["other_link"]),
                         st.sampled_from(["relative"] * 12 + ["zero", "nanosec_overflow"]))
PLAUSIBLE_COVARIANCE = st.one_of(st.just([0.0] * 9), st.floats(1e-8, 1.0).map(
    lambda v: [v, 0, 0, 0, v, 0, 0, 0, v]))
PLAUSIBLE_STEP = st.tuples(st.integers(1_000_000, 50_000_000),
                           st.tuples(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0), st.floats(6.0, 13.0)),
                           st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), st.floats(-0.5, 0.5)),
                           PLAUSIBLE_COVARIANCE, PLAUSIBLE_COVARIANCE, st.just("imu_link"),
                           st.just("relative"))
# About two steps in three plausible, so the filter runs (updates, outputs) between the hostile ones.
STEP = st.one_of(PLAUSIBLE_STEP, PLAUSIBLE_STEP, HOSTILE_STEP)
OPTIONS = st.fixed_dictionaries({
    "use_message_covariance": st.booleans(), "publish_ecef_odometry": st.booleans(),
    "publish_navsatfix": st.booleans(),
})
# Every filter: both formulations (IMU as input 15, 21; as measurements 16, 28), and for 28 the
# IMU update of the sensor errors or not.
CONFIG = st.fixed_dictionaries({
    "filter": st.sampled_from(FILTERS),
    "sensor_errors_from_imu": st.booleans(), "attitude": st.sampled_from(["multiplicative", "additive"]),
    "init_mode": st.sampled_from(["explicit", "static_levelling"]),
    "max_step_s": st.sampled_from([0.01, 0.05]), "max_gap_s": st.sampled_from([0.5, 1.0, 5.0]),
}).map(lambda d: EstimatorConfig(levelling_samples=3, **d.pop("filter"), **d))

AIDING_INPUTS = {k.name: k.sensor for k in inputs.kinds().values() if k.topic is not None}
"""The input kinds with a topic and the core sensor each feeds."""


def _message(stamp_ns: int, accel, gyro, accel_cov, gyro_cov, frame: str, nanosec_overflow: bool = False):
    """A duck-typed Imu (as rosbags hands them over: any values, any covariance length)."""
    sec, nanosec = divmod(stamp_ns, NS)
    if nanosec_overflow:  # a malformed stamp: nanosec >= 1e9 (rclpy would refuse it, a bag need not)
        sec, nanosec = sec - 1, nanosec + NS
    vec = lambda v: SimpleNamespace(x=v[0], y=v[1], z=v[2])  # noqa: E731
    return SimpleNamespace(
        header=SimpleNamespace(stamp=SimpleNamespace(sec=sec, nanosec=nanosec), frame_id=frame),
        orientation=SimpleNamespace(x=0.0, y=0.0, z=0.0, w=1.0), orientation_covariance=np.zeros(9),
        linear_acceleration=vec(accel), linear_acceleration_covariance=np.asarray(accel_cov, dtype=float),
        angular_velocity=vec(gyro), angular_velocity_covariance=np.asarray(gyro_cov, dtype=float))


def assert_symmetric_psd(flat, n: int) -> None:
    c = np.asarray(flat, dtype=float).reshape(n, n)
    assert np.isfinite(c).all()
    np.testing.assert_array_equal(c, c.T)
    scale = np.abs(c).max()
    if scale > 0.0:
        # Round-off of an eigen-decomposition is O(n eps |C|) (~1e-15 |C| here); 1e-12 |C| leaves
        # room for that and still fails any genuinely indefinite output.
        assert np.linalg.eigvalsh(c / scale).min() >= -1e-12


def assert_sane_odometry(fields: cv.OdometryFields) -> None:
    for values in (fields.position, fields.orientation, fields.linear, fields.angular):
        assert all(math.isfinite(v) for v in values)
    assert abs(math.hypot(*fields.orientation) - 1.0) < 1e-12
    assert_symmetric_psd(fields.pose_covariance, 6)
    assert_symmetric_psd(fields.twist_covariance, 6)


def assert_sane_output(out) -> None:
    if out is None:
        return
    assert isinstance(out.stamp_sec, int) and 0 <= out.stamp_nanosec < NS
    assert_sane_odometry(out.odometry)
    if out.odometry_ecef is not None:
        assert_sane_odometry(out.odometry_ecef)
    if out.navsatfix is not None:
        f = out.navsatfix
        assert all(math.isfinite(v) for v in (f.latitude_deg, f.longitude_deg, f.altitude_m))
        assert_symmetric_psd(f.position_covariance, 3)


def run_messages(config: EstimatorConfig, options: dict, steps, use_rclpy_for_valid: bool = False) -> None:
    runner = EstimatorRunner(config, NodeOptions(**options))
    stamp_ns = 1_700_000_000 * NS
    solutions = 0
    for step_ns, accel, gyro, accel_cov, gyro_cov, frame, kind in steps:
        stamp_ns += step_ns
        msg_stamp = 0 if kind == "zero" else stamp_ns
        msg = _message(msg_stamp, accel, gyro, accel_cov, gyro_cov, frame, kind == "nanosec_overflow")
        before_rejected = sum(runner.rejection_counts().values())
        before_processed, before_held = runner.counters["processed"], runner.estimator.held_readings
        before = runner.estimator.solution() if runner.estimator.initialised else None
        result = runner.process(msg)
        rejected = sum(runner.rejection_counts().values())
        # Each message is processed, rejected or held (a suspected clock jump, decided by a later
        # message: processed or rejected then).
        held = runner.estimator.held_readings
        assert (rejected - before_rejected) + (runner.counters["processed"] - before_processed) + (
            held - before_held) == 1
        if result.rejected:
            assert result.reason in ALL_REJECTION_REASONS and result.output is None
            assert runner.rejection_counts()[result.reason] >= 1
            if before is not None and before_held == 0:  # a refusal leaves the state untouched
                np.testing.assert_array_equal(runner.estimator.solution().r_e, before.r_e)
        else:
            assert result.status in ("updated", "predicted", "initialising", "initialised", "reinitialised",
                                     "held", "rebased")
        if result.status == "held":
            assert result.output is None
        elif result.status not in ("rejected", "initialising"):
            solutions += 1
            # publish_divider 1: every solution is published, or counted as a non-finite output
            assert (result.output is not None) or runner.counters["non_finite_output"] > 0
        assert_sane_output(result.output)
        event(f"status {result.status}{': ' + result.reason if result.reason else ''}")
    c = runner.counters
    held = runner.estimator.held_readings
    assert c["received"] == c["processed"] + sum(runner.rejection_counts().values()) + held
    assert c["published"] + c["non_finite_output"] == solutions
    # the node never published a non-finite output in any example so far; if it ever does, it is
    # counted (above) -- but it is a defect to report, so fail here
    assert c["non_finite_output"] == 0


# each example builds a runner and its filter for up to 30 messages: a third of the default's (fuzz_budget)
@settings(FAST, max_examples=suite_examples(3))
@given(config=CONFIG, options=OPTIONS, steps=st.lists(STEP, min_size=1, max_size=30))
def test_runner_survives_any_message_sequence(config, options, steps):
    run_messages(config, options, steps)


@FAST
@given(step=STEP, accel=ACCEL, gyro=GYRO, use=st.booleans(),
       accel_std=st.one_of(st.none(), st.floats(1e-6, 1.0)),
       gyro_std=st.one_of(st.none(), st.floats(1e-6, 1.0)))
def test_imu_reading_from_any_message(step, accel, gyro, use, accel_std, gyro_std):
    _, _, _, accel_cov, gyro_cov, frame, kind = step
    msg = _message(1_700_000_000 * NS + step[0], accel, gyro, accel_cov, gyro_cov, frame,
                   kind == "nanosec_overflow")
    reading = cv.imu_reading_from_msg(msg, use, accel_std, gyro_std)
    np.testing.assert_array_equal(reading.accel_b, np.array(accel, dtype=float))
    np.testing.assert_array_equal(reading.gyro_b, np.array(gyro, dtype=float))
    assert reading.stamp_ns == msg.header.stamp.sec * NS + msg.header.stamp.nanosec
    assert set(reading.absent) <= {cv.ACCEL_FIELD, cv.GYRO_FIELD}
    if reading.r is not None:
        assert use and not reading.absent and reading.r.shape == (6, 6)
        # the message's blocks are symmetrised exactly (the core judges their values)
        np.testing.assert_array_equal(reading.r[:3, :3], reading.r[:3, :3].T)
        np.testing.assert_array_equal(reading.r[3:, 3:], reading.r[3:, 3:].T)


@FAST
@given(accel=st.tuples(AXIS, AXIS, AXIS), gyro=st.tuples(AXIS, AXIS, AXIS),
       sec=st.integers(-2**31, 2**31 - 1), nanosec=st.integers(0, NS - 1),
       accel_cov=st.lists(COV_ENTRY, min_size=9, max_size=9),
       gyro_cov=st.lists(COV_ENTRY, min_size=9, max_size=9))
def test_imu_reading_from_an_rclpy_message(accel, gyro, sec, nanosec, accel_cov, gyro_cov):
    msg = cv.fill_imu(Imu(), accel, gyro, sec, nanosec, "imu_link", accel_cov, gyro_cov)
    reading = cv.imu_reading_from_msg(msg, True, 0.05, 0.01)
    assert reading.stamp_ns == sec * NS + nanosec
    np.testing.assert_array_equal(reading.accel_b, np.array(accel, dtype=float))
    runner = EstimatorRunner(EstimatorConfig(), NodeOptions(use_message_covariance=True))
    result = runner.process_reading(reading)
    assert result.rejected or result.status in ("initialised", "initialising")
    if result.rejected:
        assert result.reason in ALL_REJECTION_REASONS
    assert_sane_output(result.output)


def _unit(q):
    norm = math.sqrt(sum(c * c for c in q))
    return tuple(c / norm for c in q)


QUATERNION = st.one_of(
    st.tuples(AXIS, AXIS, AXIS, AXIS),  # anything, NaN, inf and zero included
    st.tuples(*[st.floats(-1.0, 1.0)] * 4).filter(lambda q: sum(c * c for c in q) > 0.01).map(_unit))


# each example runs up to 20 heading updates: a third of the others' examples
@settings(FAST, max_examples=max(settings().max_examples // 3, 1))
@given(orientations=st.lists(st.tuples(QUATERNION, st.lists(COV_ENTRY, min_size=9, max_size=9)),
                             min_size=1, max_size=20),
       interval=st.sampled_from([0.0, 0.02]))
def test_runner_survives_any_imu_orientation(orientations, interval):
    # use_imu_orientation: any orientation and covariance beside readings at rest; each reading is
    # stepped, each due orientation refused before the core or judged by it, counted either way.
    runner = EstimatorRunner(EstimatorConfig(), NodeOptions(use_imu_orientation=True,
                                                            imu_orientation_interval_s=interval))
    for k, (q, cov) in enumerate(orientations):
        msg = _message(1_700_000_000 * NS + k * 10_000_000, (0.0, 0.0, 9.81), (0.0, 0.0, 0.0), [0.0] * 9,
                       [0.0] * 9, "imu_link")
        msg.orientation = SimpleNamespace(x=q[0], y=q[1], z=q[2], w=q[3])
        msg.orientation_covariance = np.asarray(cov, dtype=float)
        result = runner.process(msg)
        assert not result.rejected
        assert_sane_output(result.output)
        counts = runner.aiding_counters["imu_orientation"]
        event("orientation " + ", ".join(sorted(k for k, v in counts.items() if v and k != "received")))
    node, core = runner.aiding_counters["imu_orientation"], runner.estimator.aiding_counters["heading"]
    assert node["received"] == sum(node[reason] for reason in AIDING_INPUT_REFUSALS) + core["received"]
    assert np.isfinite(runner.estimator.x).all() and np.isfinite(runner.estimator.p).all()
    assert runner.counters["non_finite_output"] == 0


MATRIX_ENTRY = st.one_of(st.floats(-2.0, 2.0), ANY_FLOAT, SPECIAL)


def _matrix(n: int):
    return st.one_of(
        st.lists(MATRIX_ENTRY, min_size=n * n, max_size=n * n).map(lambda v: np.array(v).reshape(n, n)),
        # a plausible covariance A A^T with some structure, scaled anywhere in the float range
        st.tuples(st.lists(st.floats(-1.0, 1.0), min_size=n * n, max_size=n * n),
                  st.sampled_from([1e-300, 1e-12, 1.0, 1e12, 1e150, 1e300])).map(
            lambda a: (lambda m: a[1] * (m @ m.T))(np.array(a[0]).reshape(n, n))),
        st.just(np.zeros((n, n))), st.just(-np.eye(n)), st.just(np.full((n, n), math.nan)),
    )


VECTOR3 = st.tuples(AXIS, AXIS, AXIS).map(np.array)
QUATERNION = st.one_of(st.tuples(AXIS, AXIS, AXIS, AXIS).map(np.array),
                       st.just(np.array([1.0, 0.0, 0.0, 0.0])), st.just(np.zeros(4)))


# each example draws 166 floats (three covariances, the state): a third of the default's (fuzz_budget)
@settings(FAST, max_examples=suite_examples(3))
@given(p=VECTOR3, q=QUATERNION, v=VECTOR3, w=VECTOR3, pose=_matrix(6), twist=_matrix(6),
       full=_matrix(9), frame=st.sampled_from(["enu", "ecef"]))
@example(p=np.zeros(3), q=np.array([1.0, 0, 0, 0]), v=np.zeros(3), w=np.zeros(3),
         pose=np.full((6, 6), 1e308), twist=np.eye(6), full=np.eye(9), frame="enu")
@example(p=np.zeros(3), q=np.array([0.0, 0.0, 1.2711610061536462e308, 1.2711610061536464e308]), v=np.zeros(3),
         w=np.zeros(3), pose=np.zeros((6, 6)), twist=-np.eye(6), full=np.zeros((9, 9)), frame="enu")
def test_odometry_fields_of_any_solution(p, q, v, w, pose, twist, full, frame):
    # 9x9 "full" covariance: the ECEF pose needs [r, v, theta] (the twist block is separate)
    solution = SimpleNamespace(p_n=p, q_nb=q, r_e=p, q_eb=q, v_b=v, w_eb_b=w, cov_pose_n=pose,
                               cov_twist_b=twist, covariance=full)
    try:
        fields = cv.odometry_fields(solution, frame)
    except ValueError:
        return  # documented: refused, the runner counts it as non_finite_output
    assert_sane_odometry(fields)


@FAST
@given(m=st.one_of(_matrix(3), _matrix(6)))
@example(m=np.full((6, 6), 1e308))   # regression: m + m.T overflowed to inf
@example(m=np.array([[1e308, -1e308], [-1e308, 1e308]]))
# regression: its Cholesky overflowed to inf/NaN without raising: returned unrepaired as if PD
@example(m=np.array([1e-300, 0.0, 3.595386269724632e158, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]).reshape(3, 3))
def test_symmetric_psd_of_any_matrix(m):
    try:
        out = nearest_positive_semidefinite(m)
    except ValueError:
        assert not np.isfinite(m).all() or np.abs(m).max() > 1e300
        return
    assert_symmetric_psd(out, m.shape[0])
    if np.isfinite(m).all() and np.abs(m).max() < 1e300:
        sym = 0.5 * m + 0.5 * m.T
        if np.linalg.eigvalsh(sym).min() > 1e-9 * np.abs(sym).max():  # clearly PD: unchanged
            np.testing.assert_array_equal(out, sym)


PARAMETER_NAMES = st.sampled_from(
    ["accel_noise_std_m_s2", "max_gap_s", "filter_states", "imu_role", "integrator", "initial_rpy_deg",
     "publish_divider", "use_message_covariance", "initial_latitude_deg", "gyro_range_rad_s",
     "no_such_parameter", "world_frame", "levelling_samples", "max_step_s", "sensor_errors_from_imu"])
PARAMETER_VALUES = st.one_of(ANY_FLOAT, SPECIAL, st.integers(-10**12, 10**12), st.booleans(),
                             st.text(max_size=5), st.lists(ANY_FLOAT, max_size=4), st.none(),
                             st.sampled_from(["rk4", "16", "euler", 1e-5, 3600.0, "measurement", "input",
                                              15, 16, 21, 28]))


@FAST
@given(changes=st.dictionaries(PARAMETER_NAMES, PARAMETER_VALUES, min_size=1, max_size=3))
def test_parameter_checks_never_raise_and_refusals_change_nothing(changes):
    runner = EstimatorRunner(EstimatorConfig(), NodeOptions())
    before_config, before_options = runner.config.to_dict(), dict(vars(runner.options))
    check = runner.check_changes(changes)
    assert isinstance(check.reason, str) and check.reason
    if not check.ok:
        assert runner.config.to_dict() == before_config and vars(runner.options) == before_options
        return
    runner.apply_changes(check)
    runner.config.validate()  # whatever was accepted is a valid config
    result = runner.process(_message(1_700_000_000 * NS, (0.0, 0.0, 9.81), (0.0, 0.0, 0.0),
                                     [0.0] * 9, [0.0] * 9, "imu_link"))
    assert_sane_output(result.output)


# each example builds a runner and its filter: a third of the default's (fuzz_budget)
@settings(FAST, max_examples=suite_examples(3))
@given(p=st.tuples(AXIS, AXIS, AXIS), q=st.tuples(AXIS, AXIS, AXIS, AXIS),
       cov=st.one_of(st.none(), st.lists(st.one_of(st.floats(0.0, 10.0), ANY_FLOAT, SPECIAL),
                                         min_size=36, max_size=36)))
@example(p=(0.0, 0.0, 0.0), q=(0.0, 0.0, 0.0, 1.3407807929942597e154), cov=None)  # regression: norm overflow
@example(p=(0.0, 0.0, 0.0), q=(0.0, 0.0, 0.0, 1.0), cov=[0.0] * 35 + [8.98846567431158e307])  # regression
@example(p=(0.0, 1.2711610061536462e308, 1.2711610061536464e308), q=(0.0, 0.0, 0.0, 1.0), cov=None)  # too
def test_set_pose_with_anything_then_the_next_output_is_sane(p, q, cov):
    runner = EstimatorRunner(EstimatorConfig(), NodeOptions())
    runner.process(_message(1_700_000_000 * NS, (0.0, 0.0, 9.81), (0.0, 0.0, 0.0), [0.0] * 9, [0.0] * 9,
                            "imu_link"))
    try:
        runner.set_pose(p, q, cov)
    except ValueError:
        assert runner.pending_pose is None
        return
    result = runner.process(_message(1_700_000_001 * NS, (0.0, 0.0, 9.81), (0.0, 0.0, 0.0), [0.0] * 9,
                                     [0.0] * 9, "imu_link"))
    assert result.status == "initialised" or result.rejected
    assert_sane_output(result.output)
    assert runner.counters["non_finite_output"] == 0


# --- aiding messages amid the IMU stream -----------------------------------------------------------
DEG_NEAR = st.one_of(st.floats(-2e-5, 2e-5), st.just(0.09))  # within metres of the origin, or 10 km off
FIX_NUMBER = st.one_of(DEG_NEAR, DEG_NEAR, ANY_FLOAT, SPECIAL)
FIX_COVARIANCE = st.one_of(st.floats(0.01, 100.0).map(lambda v: [v, 0, 0, 0, v, 0, 0, 0, 4 * v]),
                           st.just([-1.0] + [0.0] * 8), st.just([0.0] * 9), st.lists(COV_ENTRY, min_size=9,
                                                                                      max_size=9))
DIFFERENTIAL_DRIVE = np.diag([0.01, 1e6, 1e6, 1e6, 1e6, 1e3])
"""A differential drive's twist covariance: the forward speed measured, the rest not (1e6)."""
TWIST_COVARIANCE = st.one_of(
    st.just(DIFFERENTIAL_DRIVE),
    st.floats(1e-4, 1.0).map(lambda v: np.diag([v, v, 1e6, 1e6, 1e6, v])),
    st.just(np.zeros((6, 6))),                           # unknown
    st.just(np.full((6, 6), 1e6)),                       # nothing measured
    st.lists(COV_ENTRY, min_size=36, max_size=36).map(lambda v: np.array(v).reshape(6, 6)),
)
AIDING_STAMP_NS = st.one_of(st.integers(-1_500_000_000, 100_000_000),  # late (history), now, ahead
                            st.sampled_from([0, 0, -1, 1, 3600 * NS, -3600 * NS, 10**13]))
SPEED = st.one_of(st.floats(-0.5, 0.5), AXIS)
HOSTILE_AIDING = st.tuples(
    st.sampled_from(["fix", "fix", "wheel_odometry", "gnss_velocity"]), AIDING_STAMP_NS,
    st.sampled_from(["relative"] * 10 + ["zero"]),
    st.tuples(FIX_NUMBER, FIX_NUMBER, st.one_of(st.floats(-5.0, 5.0), ANY_FLOAT)), FIX_COVARIANCE,
    st.sampled_from([0, 1, 2, 3, 3, 7]), st.sampled_from([0, 0, 0, 1, 2, -1, -2, -100]),
    st.tuples(SPEED, SPEED, SPEED), TWIST_COVARIANCE,
    st.sampled_from(["base_link"] * 4 + ["odom", "", "wheel"]))
PLAUSIBLE_AIDING = st.tuples(
    st.sampled_from(["fix", "wheel_odometry", "gnss_velocity"]), st.integers(-200_000_000, 0),
    st.just("relative"),
    st.tuples(st.floats(-2e-5, 2e-5), st.floats(-2e-5, 2e-5), st.floats(-3.0, 3.0)),
    st.floats(0.5, 25.0).map(lambda v: [v, 0, 0, 0, v, 0, 0, 0, 4 * v]), st.sampled_from([0, 2, 3]),
    st.just(0), st.tuples(st.floats(-0.3, 0.3), st.just(0.0), st.just(0.0)),
    st.sampled_from([DIFFERENTIAL_DRIVE, np.diag([0.04, 0.04, 0.04, 1e6, 1e6, 0.1])]),
    st.just("base_link"))
# About two messages in three plausible, so the filter applies (and gates, and replays) between the others.
AIDING = st.one_of(PLAUSIBLE_AIDING, PLAUSIBLE_AIDING, HOSTILE_AIDING)
POSITION_SOURCE = st.sampled_from(["config", "first_fix"])
AIDED_CONFIG = st.tuples(CONFIG, POSITION_SOURCE, POSITION_SOURCE, st.booleans()).map(
    lambda c: c[0].replace(init_position=c[1], datum=c[2],
                           wheel_lever_arm_m=[0.3, -0.2, 0.0] if c[3] else [0.0, 0.0, 0.0]))
AIDED_STEP = st.one_of(st.tuples(st.just("imu"), STEP), st.tuples(st.just("imu"), PLAUSIBLE_STEP),
                       st.tuples(st.just("imu"), PLAUSIBLE_STEP), st.tuples(st.just("aiding"), AIDING))


def _aiding_message(kind: str, stamp_ns: int, lla, fix_cov, cov_type: int, status: int, v, twist_cov,
                    child: str):
    """A duck-typed NavSatFix, TwistWithCovarianceStamped or Odometry (as rosbags hands them over)."""
    sec, nanosec = divmod(stamp_ns, NS)
    header = SimpleNamespace(stamp=SimpleNamespace(sec=sec, nanosec=nanosec), frame_id="gnss")
    if kind == "fix":
        return SimpleNamespace(header=header, status=SimpleNamespace(status=status, service=1),
                               latitude=55.0 + lla[0], longitude=37.0 + lla[1], altitude=200.0 + lla[2],
                               position_covariance=np.asarray(fix_cov, dtype=float),
                               position_covariance_type=cov_type)
    vec = SimpleNamespace(x=v[0], y=v[1], z=v[2])
    twist = SimpleNamespace(twist=SimpleNamespace(linear=vec, angular=SimpleNamespace(x=0.0, y=0.0, z=0.0)),
                            covariance=twist_cov.reshape(-1))
    return SimpleNamespace(header=header, twist=twist, child_frame_id=child)


def run_aided(config: EstimatorConfig, wheel_frame_id: str, steps) -> None:
    runner = EstimatorRunner(config, NodeOptions(wheel_frame_id=wheel_frame_id))
    stamp_ns = 1_700_000_000 * NS
    for kind, step in steps:
        if kind == "imu":
            stamp_ns += step[0]
            result = runner.process(_message(0 if step[6] == "zero" else stamp_ns, *step[1:6],
                                             step[6] == "nanosec_overflow"))
            assert_sane_output(result.output)
            continue
        kind, offset_ns, stamp_kind, *fields = step
        sensor = AIDING_INPUTS[kind]
        core_before = runner.estimator.aiding_counters[sensor]["received"]
        x_before = runner.estimator.x
        msg_stamp = 0 if stamp_kind == "zero" else max(stamp_ns + offset_ns, 1)
        result = runner.process_input(kind, _aiding_message(kind, msg_stamp, *fields))
        core_received = runner.estimator.aiding_counters[sensor]["received"] - core_before
        if result.rejected and result.reason in AIDING_INPUT_REFUSALS:
            assert core_received == 0 and runner.estimator.x is x_before
        else:
            assert core_received == 1
            assert result.status in ("applied", "gated", "recovered", "pending") or (
                result.rejected and result.reason in AIDING_REFUSALS)
        if result.status == "pending" or (result.rejected and result.reason != "numerical"):
            # a refusal, or a wait, changes nothing; a late one the gate found numerically unusable
            # has had the readings since its stamp run again, their intervals split at it, as in-order
            # arrival would have
            assert runner.estimator.x is x_before
        if runner.estimator.initialised:
            assert np.isfinite(runner.estimator.x).all() and np.isfinite(runner.estimator.p).all()
        event(f"{kind} {result.status}{': ' + result.reason if result.reason else ''}")
    for kind, sensor in AIDING_INPUTS.items():
        node = runner.aiding_counters[kind]
        refused = sum(node[reason] for reason in AIDING_INPUT_REFUSALS)
        assert node["received"] == refused + runner.estimator.aiding_counters[sensor]["received"]
    assert runner.counters["non_finite_output"] == 0


def _aid(kind, offset_ns=0, lla=(0.0, 0.0, 0.0), fix_cov=(1.0, 0, 0, 0, 1.0, 0, 0, 0, 4.0), cov_type=2,
         status=0, v=(0.0, 0.0, 0.0), twist_cov=DIFFERENTIAL_DRIVE, child="base_link", stamp="relative"):
    return "aiding", (kind, offset_ns, stamp, lla, list(fix_cov), cov_type, status, v, twist_cov, child)


_REST = ("imu", (10_000_000, (0.0, 0.0, 9.81), (0.0, 0.0, 0.0), [0.0] * 9, [0.0] * 9, "imu_link", "relative"))


# each example runs the filter through its updates and replays: a third of the others' examples
@settings(FAST, max_examples=max(settings().max_examples // 3, 1))
@given(config=AIDED_CONFIG, wheel_frame_id=st.sampled_from(["", "wheel"]),
       steps=st.lists(AIDED_STEP, min_size=1, max_size=40))
@example(config=EstimatorConfig(), wheel_frame_id="", steps=[
    _REST, _REST, _aid("fix", lla=(math.nan, 0.0, 0.0)), _aid("fix", lla=(1e300, -1e300, 1e300)),
    _aid("fix", lla=(0.09, 0.0, 0.0)),                        # 10 km away
    _aid("fix", -20_000_000), _aid("fix", -30_000_000),       # time backwards on that sensor
    _aid("fix", fix_cov=[-1.0] + [0.0] * 8, cov_type=0), _aid("fix", fix_cov=[-1.0] + [0.0] * 8, cov_type=3),
    _aid("wheel_odometry", child="odom"), _aid("wheel_odometry", v=(math.inf, 0.0, 0.0)),
    _aid("fix", status=-1), _aid("fix", stamp="zero"), _aid("gnss_velocity", 3600 * NS), _REST])
# found by the nightly run: a late odometry whose innovation overflows is refused (numerical) after the
# readings since its stamp were run again, their intervals split at it: the state is not the one before
@example(config=EstimatorConfig(imu_role="measurement", filter_states=16, max_step_s=0.01, max_gap_s=0.5),
         wheel_frame_id="", steps=[("imu", (1_000_000, (0.0, 0.0, 6.0), *_REST[1][2:]))] * 11 + [
             _aid("wheel_odometry", -379, v=(0.0, 0.0, 1.9e153), twist_cov=np.zeros((6, 6)))])
def test_runner_survives_any_aiding_messages_amid_the_imu_stream(config, wheel_frame_id, steps):
    """Every aiding message is refused with a counted reason (before the core or by it) or fused;
    a refusal leaves the state as it was, nothing is lost from the accounting (received = refused
    before the core + taken by it), the state stays finite and no output is non-finite."""
    run_aided(config, wheel_frame_id, steps)
