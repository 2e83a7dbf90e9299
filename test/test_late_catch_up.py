"""Late measurements caught up over the following readings (``sins_ukf_core.late``, the estimator
node's policy): no re-run inside the call that brings one, a bounded number of re-run steps per
reading, and once caught up the in-order filter's state and covariance to the bit."""

from __future__ import annotations

import numpy as np
import pytest
from param_helpers import FILTERS
from test_aiding import config_for, fixes_as_observations, simulated

from sins_ukf_core.config import EstimatorConfig
from sins_ukf_core.estimator import Estimator
from sins_ukf_core.sim.aiding import GnssReceiver, WheelOdometer
from sins_ukf_core.sim.trajectory import Manoeuvring

BUDGET = 3
"""Re-run steps a catch-up may take per reading in these tests (the node's default is 8)."""


def _counting_steps(est: Estimator) -> list[int]:
    """Count the filter steps (``_run_step``: a live reading or a re-run one) in ``calls[0]``."""
    calls = [0]
    run_step = est._run_step

    def counted(*args, **kwargs):
        calls[0] += 1
        return run_step(*args, **kwargs)

    est._run_step = counted
    return calls


def _observations(est: Estimator, trajectory, duration_s: float):
    fixes = GnssReceiver(rate_hz=2.0).fixes(trajectory, duration_s, seed=3)
    wheel = WheelOdometer(rate_hz=5.0).speeds(trajectory, duration_s, seed=4)
    return fixes_as_observations(est, fixes) + [est.aiding.wheel_speed(t, v, 0.1)
                                                for t, v in zip(wheel.t, wheel.speed_m_s, strict=True)]


def _run(est: Estimator, imu_data, arrivals, budget: int | None):
    """Feed the readings and the ``(arrival time, observation)`` pairs; with a ``budget``, catch up
    after each reading by at most that many steps. Returns the most steps any one call ran (the
    reading's step and its catch-up; a ``fuse``)."""
    calls, worst = _counting_steps(est), {"fuse": 0, "reading": 0}
    pending = sorted(arrivals, key=lambda a: a[0])
    for k, t in enumerate(imu_data.t):
        while pending and pending[0][0] <= t:
            calls[0] = 0
            est.fuse(pending.pop(0)[1])
            worst["fuse"] = max(worst["fuse"], calls[0])
        calls[0] = 0
        est.step(t, imu_data.accel_b[k], imu_data.gyro_b[k])
        if budget is not None:
            est.catch_up(budget)
        worst["reading"] = max(worst["reading"], calls[0])
    return worst


def _three_ways(config: EstimatorConfig):
    """``(case, delay_s, budget, estimator)`` for in-order arrival, 0.25 s late replayed at once and
    0.25 s late caught up within :data:`BUDGET` steps a reading, each a new estimator of ``config``."""
    for case, delay_s, budget in (("in order", 0.0, None), ("replayed", 0.25, None),
                                  ("caught up", 0.25, BUDGET)):
        est = Estimator(config)
        if budget is not None:
            est.catch_up_steps = budget
        yield case, delay_s, budget, est


@pytest.mark.parametrize("filter_", FILTERS, ids=lambda f: f"{f['imu_role']}-{f['filter_states']}")
def test_caught_up_late_measurements_give_the_in_order_filter_with_bounded_work(filter_):
    """Fixes and wheel speeds 0.25 s late (25 readings), several in flight at once: no step inside
    ``fuse``, at most one plus the budget per reading, and once caught up exactly the state and
    covariance of in-order arrival, each applied late and counted once."""
    trajectory = Manoeuvring(duration_s=10.0)
    imu_data, _ = simulated(trajectory, 4.0)
    config = config_for(trajectory, imu_data, **filter_)
    results = {}
    for case, delay_s, budget, est in _three_ways(config):
        observations = _observations(est, trajectory, 3.5)
        # delay 0: before the first reading past its stamp (the pending path), as test_aiding's run
        arrivals = [(o.t + delay_s if delay_s else o.t - 1e-9, o) for o in observations]
        worst = _run(est, imu_data, arrivals, budget)
        est.catch_up(10**6)  # the last ones: caught up over readings that never came
        counts = est.aiding_counters
        results[case] = est.x, est.p, dict(counts["gnss_position"]), dict(counts["wheel_velocity"]), worst
        if budget is not None:  # several in flight at once: merged into catch-ups in progress
            c = est.catch_up_counts
            assert c["forked"] == c["completed"] > 0 and c["merged"] > 0 and c["abandoned"] == 0
    x0, p0, fix0, wheel0, _ = results["in order"]
    x1, p1, fix1, wheel1, worst1 = results["replayed"]
    x2, p2, fix2, wheel2, worst2 = results["caught up"]
    assert worst1["fuse"] >= 25  # the replay re-runs the 25 readings inside fuse (what the bound forbids)
    assert worst2 == {"fuse": 0, "reading": 1 + BUDGET}
    for counts in (fix1, fix2, wheel1, wheel2):
        assert counts["applied_late"] == counts["applied"] == counts["received"]
    assert fix0["applied"] == fix1["applied"] and wheel0["applied"] == wheel1["applied"]
    np.testing.assert_array_equal(x1, x0)
    np.testing.assert_array_equal(p1, p0)
    np.testing.assert_array_equal(x2, x0)
    np.testing.assert_array_equal(p2, p0)


def test_a_later_stamp_first_then_an_earlier_one_behind_the_shadow_merge_into_one_catch_up():
    """A fix 0.30 s late forks a catch-up; after it has run some steps a wheel speed 0.35 s late
    (stamped before the shadow's time) makes the shadow rewind its own history; one catch-up, both
    applied late, and the in-order result to the bit."""
    trajectory = Manoeuvring(duration_s=10.0)
    imu_data, _ = simulated(trajectory, 2.0)
    config = config_for(trajectory, imu_data)
    results = []
    for late in (False, True):
        est = Estimator(config)
        est.catch_up_steps = 2
        fix = fixes_as_observations(est, GnssReceiver(rate_hz=1.0).fixes(trajectory, 1.05, seed=3))[0]
        wheel = est.aiding.wheel_speed(0.905, 1.0, 0.1)
        # in order: before the first reading past each stamp; late: fix at 1.30 s, wheel at 1.34 s
        arrivals = ([(1.30, fix), (1.34, wheel)] if late
                    else [(fix.t - 1e-9, fix), (wheel.t - 1e-9, wheel)])
        _run(est, imu_data, arrivals, 2)
        est.catch_up(10**6)
        results.append((est.x, est.p, dict(est.catch_up_counts)))
    (x0, p0, _), (x1, p1, counted) = results
    assert counted["forked"] == 1 and counted["merged"] == 1 and counted["completed"] == 1
    assert counted.get("abandoned", 0) == 0
    np.testing.assert_array_equal(x1, x0)
    np.testing.assert_array_equal(p1, p0)


def _forked_catch_up(catch_up_steps: int) -> tuple[Estimator, object]:
    """An estimator 100 readings into a manoeuvring run (the readings returned too) that has just
    forked a catch-up (``catch_up_steps`` a reading) for a fix 0.6 s late."""
    trajectory = Manoeuvring(duration_s=10.0)
    imu_data, _ = simulated(trajectory, 1.2)
    est = Estimator(config_for(trajectory, imu_data))
    est.catch_up_steps = catch_up_steps
    for k in range(100):
        est.step(imu_data.t[k], imu_data.accel_b[k], imu_data.gyro_b[k])
    fix = fixes_as_observations(est, GnssReceiver(rate_hz=2.0).fixes(trajectory, 0.6, seed=3))[0]
    assert est.fuse(fix).status == "catching_up"
    return est, imu_data


def test_a_reset_under_a_catch_up_drops_it_and_counts_the_measurement():
    """The history the shadow was to join is gone: dropped, ``abandoned``, the fix ``too_old``; the
    restarted filter is not replaced by the old shadow."""
    est, _ = _forked_catch_up(catch_up_steps=1)
    assert est.catching_up
    est.reset()
    assert not est.catching_up and est.catch_up(10**6) == 0
    assert est.catch_up_counts["abandoned"] == 1 and est.aiding_counters["gnss_position"]["too_old"] == 1
    assert est.x is None


def test_the_node_runner_catches_up_a_late_fix_over_the_following_imu_messages():
    """The node's runner (``catch_up``): a fix 0.3 s late runs no step in its callback, each IMU
    message then at most one plus ``late_catch_up_steps``, and once caught up the state of the
    runner that replays at once (``process_bag``'s), to the bit; /diagnostics counts the catch-up."""
    from test_runner_aiding import _fix, _imu

    from sins_ukf_ros.diagnostics import DiagnosticsReport
    from sins_ukf_ros.params import NodeOptions
    from sins_ukf_ros.runner import EstimatorRunner

    fix = _fix(1000 * 1_000_000_000 + 200_000_000, lat=55.00001)  # at reading 20, about 1 m north
    states = []
    for catch_up in (False, True):
        options = NodeOptions(late_catch_up_steps=BUDGET)
        runner = EstimatorRunner(EstimatorConfig(), options, catch_up=catch_up)
        calls = _counting_steps(runner.estimator)
        for k in range(50):
            runner.process(_imu(k))
        calls[0] = 0
        assert runner.process_input("fix", fix).status == ("catching_up" if catch_up else "applied")
        assert calls[0] == (0 if catch_up else 30)
        worst = 0
        for k in range(50, 80):
            calls[0] = 0
            runner.process(_imu(k))
            runner.catch_up(1)
            worst = max(worst, calls[0])
        assert worst == (1 + BUDGET if catch_up else 1)
        assert not runner.estimator.catching_up
        assert runner.estimator.aiding_counters["gnss_position"]["applied_late"] == 1
        states.append((runner.estimator.x, runner.estimator.p))
    np.testing.assert_array_equal(states[1][0], states[0][0])
    np.testing.assert_array_equal(states[1][1], states[0][1])
    _, _, values = DiagnosticsReport(runner).report()
    assert dict(values)["late catch-ups (forked, merged, completed, abandoned)"] == "1, 0, 1, 0"


@pytest.mark.parametrize(("steps", "batch", "counted"), [(1, 1, None), (3, 10, 2), (2, 5, 2)])
def test_the_node_runner_s_catch_up_completes_whatever_its_budget(steps, batch, counted):
    """Batches of ``batch`` IMU messages, of which at most ``counted`` count for the budget (the
    node's cap after a stall), ``late_catch_up_steps`` ``steps``: the live filter queues one re-run
    step a message, so a budget of ``steps x counted`` at or below the batch never caught up (1 x 1,
    3 x 2 against 10, review); the runner keeps it above the batch, and the fix is applied."""
    from test_runner_aiding import _fix, _imu

    from sins_ukf_ros.params import NodeOptions
    from sins_ukf_ros.runner import EstimatorRunner

    runner = EstimatorRunner(EstimatorConfig(), NodeOptions(late_catch_up_steps=steps), catch_up=True)
    for k in range(50):
        runner.process(_imu(k))
    fix = _fix(1000 * 1_000_000_000 + 200_000_000, lat=55.00001)  # at reading 20: 30 to re-run
    assert runner.process_input("fix", fix).status == "catching_up"
    k = 50
    while runner.estimator.catching_up and k < 50 + 40 * batch:
        for _ in range(batch):
            runner.process(_imu(k))
            k += 1
        runner.catch_up(batch, counted)
    assert not runner.estimator.catching_up, k
    assert runner.estimator.aiding_counters["gnss_position"]["applied_late"] == 1


def test_a_re_run_step_that_overflows_drops_the_catch_up_and_leaves_the_live_filter():
    """Finite input that overflows in a re-run step (simulated: the step's advance fails): the
    shadow is dropped, ``abandoned``, the fix counted ``numerical``, the live state untouched."""
    est, imu_data = _forked_catch_up(catch_up_steps=4)
    live = est.x, est.p, est.t, est.timeline.steps
    advance = est._advance
    est._advance = lambda *args: None  # as the step reports an overflow
    assert est.catch_up(4) == 1
    est._advance = advance
    assert all(now is then for now, then in zip((est.x, est.p, est.t, est.timeline.steps), live, strict=True))
    assert not est.catching_up
    assert est.catch_up_counts["abandoned"] == 1
    counts = est.aiding_counters["gnss_position"]
    assert counts["numerical"] == 1 and counts.get("applied_late", 0) == 0
    est.step(imu_data.t[100], imu_data.accel_b[100], imu_data.gyro_b[100])
    assert est.t == imu_data.t[100]


@pytest.mark.parametrize("window_s", [0.5, 0.9])
def test_late_gnss_velocities_with_the_mean_rate_give_the_in_order_filter(window_s):
    """GNSS velocities with a lever arm and ``gnss_velocity_rate_window_s`` (the mean gyro reading
    of the window before the stamp, from the history), stamped at readings' stamps. In order each is
    applied at once, just after its reading; late (0.25 s) and replayed or caught up, the filter
    must end where in-order arrival left it, to the bit. So the mean cannot take the reading at the
    stamp (a replay runs that step again before it is recorded: 0.5 s), and the history must keep
    the window's readings behind a stamp as late as ``history_s`` (1 s here; 0.9 s behind a stamp
    0.25 s late reaches 1.15 s back)."""
    trajectory = Manoeuvring(duration_s=10.0)
    imu_data, _ = simulated(trajectory, 3.0)
    config = config_for(trajectory, imu_data, gnss_lever_arm_m=[1.0, 0.5, 0.3],
                        calibrate_gnss_lever_arm_std_m=0.1, gnss_velocity_rate_window_s=window_s)
    fixes = GnssReceiver(rate_hz=2.0, velocity_std_m_s=0.05).fixes(trajectory, 2.6, seed=3)
    at_readings = [imu_data.t[np.argmin(np.abs(imu_data.t - t))] for t in fixes.t]
    results = {}
    for case, delay_s, budget, est in _three_ways(config):
        velocities = [est.aiding.velocity_enu(t, v, lla[0], lla[1], cov) for t, v, lla, cov in
                      zip(at_readings, fixes.v_enu_m_s, fixes.lla, fixes.velocity_covariance_enu,
                          strict=True)]
        # delay 0: fused between its reading and the next (at once, at the newest reading's stamp)
        _run(est, imu_data, [(o.t + (delay_s or 1e-6), o) for o in velocities], budget)
        est.catch_up(10**6)
        counts = est.aiding_counters["gnss_velocity"]
        assert counts["applied"] == counts["received"] == len(velocities), dict(counts)
        results[case] = est.x, est.p
    for case in ("replayed", "caught up"):
        np.testing.assert_array_equal(results[case][0], results["in order"][0], err_msg=case)
        np.testing.assert_array_equal(results[case][1], results["in order"][1], err_msg=case)
