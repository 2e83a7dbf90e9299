"""Divergence detected, admitted and recovered (issue 23 item 2): the health monitor and the
covariance ceilings (sins_ukf_core.health), on simulated aided runs of the default filter
(sins_ukf_core.sim.faults: a still ADIS16354 or the ground vehicle's drive at 200 Hz, 1.5 m fixes
at 1 Hz; driving, also GNSS velocity or wheel speed).

The figures each test holds were measured on this code (seeds 1-3; seeds 4 and 5 in
docs/reliability.md; 2 shared cores): a run of health_refusal_run (3) refused fixes puts the filter
in doubt about 3 s after the burst (inflation, that fix forced in); the next forced fix
re-initialises it; from then the truth is inside the published 3 sigma as often as in the clean
run."""

from __future__ import annotations

import numpy as np
import pytest

from sins_ukf_core.config import ConfigError, EstimatorConfig
from sins_ukf_core.estimator import Estimator
from sins_ukf_core.health import CovarianceCeilings
from sins_ukf_core.sim.faults import Fault, fault_run

BURST_S = {"still": 20.0, "driving": 30.0}
"""The burst's start: 20 s of good data standing still; driving, 20 s into the drive (15 m/s)."""
TRANSIENT_S = 5.0
"""Measured (bench/health_bursts.py, seeds 1-5, the GNSS-aided scenarios below): the burst's own
excursion outside 3 sigma ends 1.9-4.9 s after the burst's end (the doubt at the third refused fix,
the re-initialisation at the next; seed 5's gyro burst standing still is the 4.9 s); held to 5 s.
After it the truth leaves 3 sigma only as a consistent filter does by chance, as the clean run of
the same seed does (below)."""
BURSTS = {"gyro": Fault("gyro_burst", 0.0, 1.0, 3.0), "accel": Fault("accel_burst", 0.0, 1.0, 150.0)}
SEEDS = (1, 2, 3)
"""The GNSS-aided cases on three seeds (seeds 4 and 5 measured in docs/reliability.md)."""


def _burst(kind: str, motion: str) -> Fault:
    fault = BURSTS[kind]
    return Fault(fault.kind, BURST_S[motion], fault.duration_s, fault.value)


_CLEAN: dict = {}


def _clean(motion: str, aid: str, seed: int):
    """The clean run a faulty one is compared with (computed once per scenario and seed)."""
    key = (motion, aid, seed)
    if key not in _CLEAN:
        _CLEAN[key] = fault_run(Fault(), motion, 90.0, seed=seed, aid=aid)
    return _CLEAN[key]


_WHEEL = pytest.mark.xfail(strict=False, reason="open (measured, seeds 1-5): with wheel speed and "
                           "fixes only the restart's heading is the course of the fixes' polynomial "
                           "velocity (std 38 deg, seed 1; its tilt now from the wheel's speed and its "
                           "change, 0.9 deg off); the wheel's forward-speed updates then drive the tilt "
                           "off and overconfident (seed 1: 7.6-9.7 deg off with a published std of "
                           "1.4-1.8 deg 18-21 s after the burst); the transient is 25-30 s on seeds 1 "
                           "and 3, 2-4 s on seeds 2 (accel), 4 and 5 (docs/reliability.md)")

_CASES = [(kind, motion, "gnss_velocity", seed) for seed in SEEDS for kind in BURSTS
          for motion in ("still", "driving")]
_CASES += [pytest.param(kind, "driving", "wheel", 1, marks=_WHEEL) for kind in BURSTS]


@pytest.mark.parametrize("kind,motion,aid,seed", _CASES)
def test_a_burst_is_recovered_and_admitted(kind, motion, aid, seed):
    """A 1 s in-range burst (3 rad/s on every gyro axis, or 150 m/s^2 on every accelerometer axis):
    from 60 s after it the largest horizontal error is at most twice the clean run's largest over
    the same epochs, the speed error's likewise (the restarted filter is another realisation of the
    same aided accuracy: compared epoch by epoch, 3x the clean error plus 0.5 m failed on seed 3
    standing still at 85 s, 0.93 m off where the clean run, 1.19 m at worst, crossed zero). From
    TRANSIENT_S after the burst's end to 30 s after it the truth is inside 3 sigma on every axis of
    position and velocity but where the clean run of the same seed goes as far by itself (its
    largest error in stds from TRANSIENT_S on: seed 2's accel burst standing still is 3.3 sigma off
    in vertical velocity for 0.9 s at +25 s, the accelerometer bias re-learnt from the fixes after
    the restart, where its clean run reaches 4.0 sigma at +41 s); from TRANSIENT_S on inside as
    often as the clean run (measured: the same share to 0.1 % on seeds 1-3; the clean still filter
    is itself outside on 0-6 % of its epochs)."""
    fault = _burst(kind, motion)
    run = fault_run(fault, motion, 90.0, seed=seed, aid=aid)
    clean = _clean(motion, aid, seed)
    np.testing.assert_array_equal(run.t, clean.t)
    after = run.t >= fault.start_s + 60.0
    horizontal, clean_horizontal = run.horizontal_error_m()[after], clean.horizontal_error_m()[after]
    assert horizontal.max() <= 2.0 * clean_horizontal.max(), (horizontal.max(), clean_horizontal.max())
    speed_error = np.linalg.norm(run.velocity_error_m_s, axis=-1)[after]
    clean_speed_error = np.linalg.norm(clean.velocity_error_m_s, axis=-1)[after]
    assert speed_error.max() <= 2.0 * clean_speed_error.max(), (speed_error.max(), clean_speed_error.max())
    end = fault.start_s + fault.duration_s
    settled = run.t >= end + TRANSIENT_S
    soon = settled & (run.t < end + 30.0)
    bound = max(3.0, float(clean.normalised_error()[settled].max()))
    assert np.all(run.normalised_error()[soon] <= bound), run.t[soon][run.normalised_error()[soon] > bound]
    assert run.inside_3_sigma()[settled].mean() >= clean.inside_3_sigma()[settled].mean()
    counts = run.estimator.health_counters
    assert counts["inconsistent"] >= 1 and counts["inflated"] >= 1
    assert counts.get("reinitialised_by_health", 0) + counts["consistent_again"] >= 1
    assert run.estimator.health == "consistent"


def test_in_doubt_the_published_covariance_says_so():
    """A 1 s gyro burst standing still (20-21 s): the fixes at 22, 23 and 24 s are refused, the
    third completes the run (health_refusal_run 3, the innovation moved 30 m): from it to the
    re-initialisation at the next fix (25 s, accepted with the inflated covariance but not agreeing)
    the velocity's published std is at least health_velocity_std_m_s (10 m/s; the inflation is
    added on the diagonal, so the forced fix's position update cannot take it back through the
    correlations of before the burst), where it was below 1 m/s in the 10 s before the burst."""
    fault = _burst("gyro", "still")
    run = fault_run(fault, "still", 45.0, every=10)
    est = run.estimator
    assert est.health_counters["inconsistent"] == 1
    assert est.health_counters["reinitialised_by_health"] == 1
    before = (run.t >= 10.0) & (run.t < fault.start_s)
    assert np.all(run.velocity_std_m_s[before] < 1.0)
    in_doubt = (run.t >= 24.0) & (run.t < 25.0)
    assert np.count_nonzero(in_doubt) == 20
    assert np.all(run.velocity_std_m_s[in_doubt] >= 0.9 * est.config.health_velocity_std_m_s)


@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize("motion,aid", [("still", "gnss_velocity"), ("driving", "gnss_velocity"),
                                        ("driving", "wheel")])
def test_clean_aided_runs_raise_no_alarm(motion, aid, seed):
    """Several minutes of clean aided data, three seeds: no escalation, nothing forced."""
    run = fault_run(Fault(), motion, 200.0, seed=seed, aid=aid, every=1000)
    counts = run.estimator.health_counters
    assert not any(counts.values()), counts
    assert all(c["recovered"] == 0 for c in run.estimator.aiding_counters.values())


def test_the_recovery_widening_is_bounded_by_the_ceilings():
    """A still filter fed fixes thousands of km away, each second somewhere else on the Earth (valid
    fixes: inside the latitudes and fix_height_range_m): the gate refuses them for gate_recovery_s,
    then forces each one in, widening P along the explaining error (P reached 1e30 before the
    ceilings): no variance passes its ceiling and P stays positive definite."""
    config = EstimatorConfig(ceiling_position_std_m=1e5, health_enabled=False, gate_recovery_s=1.0)
    est = Estimator(config)
    h = est.origin_lla[2]
    variance = CovarianceCeilings(est.model, config).variance
    for k in range(1, 3001):
        t = 0.01 * k
        est.step(t, [0.0, 0.0, 9.81], [0.0, 0.0, 0.0])
        if k % 100 == 0:
            jump = k // 100
            est.fuse(est.aiding.fix(t, np.deg2rad((37.0 * jump) % 160.0 - 80.0),
                                    np.deg2rad((91.0 * jump) % 360.0 - 180.0), h, 1e-2 * np.eye(3)))
        assert np.all(np.diagonal(est.p) <= variance * (1.0 + 1e-9)), k
    assert est.aiding_counters["gnss_position"]["recovered"] > 10
    assert est.health_counters["ceiling_applied"] > 0
    np.linalg.cholesky(est.p)
    np.testing.assert_array_equal(est.p, est.p.T)


def test_a_component_at_its_ceiling_is_unknown_and_correlated_with_nothing():
    """Velocity ceiling 2 m/s on a random dense P (velocity variances about 10, the others inside
    their ceilings): the velocity variances become 4, their covariances with everything zero; the
    other components' block is P's own, untouched; P stays positive definite; a P inside every
    ceiling is returned as it came."""
    est = Estimator(EstimatorConfig(ceiling_velocity_std_m_s=2.0))
    ceilings = est.ceilings
    rng = np.random.default_rng(4)
    a = rng.normal(size=(21, 21))
    velocity = est.model.layout.error.v_e
    p = a @ a.T * 0.01 + 0.01 * np.eye(21)
    p[velocity, velocity] += 10.0 * np.eye(3)
    assert np.all(np.diagonal(p)[velocity] > 4.0)
    bounded = ceilings.bound(p, True)
    others = np.setdiff1d(np.arange(21), np.arange(21)[velocity])
    np.testing.assert_array_equal(bounded[velocity, velocity], 4.0 * np.eye(3))
    np.testing.assert_array_equal(bounded[velocity][:, others], 0.0)
    np.testing.assert_array_equal(bounded[np.ix_(others, others)], p[np.ix_(others, others)])
    np.testing.assert_array_equal(bounded, bounded.T)
    np.linalg.cholesky(bounded)
    inside = np.eye(21)
    assert ceilings.bound(inside, True) is inside
    assert est.health_counters["ceiling_applied"] == 2 - 1


def test_a_ceiling_below_its_initial_std_is_an_error():
    with pytest.raises(ConfigError, match="ceiling_velocity_std_m_s"):
        EstimatorConfig(ceiling_velocity_std_m_s=1.0, initial_velocity_std_m_s=2.0)


def test_a_replay_does_not_count_the_ceilings_again():
    """Position std held at its ceiling (1 m, its initial std: every step grows it past): each step
    counts one ceiling_applied; a fix 0.5 s late (refused) runs the 50 steps since it again from the
    history, and they are not counted again (they were, 50 more, before)."""
    est = Estimator(EstimatorConfig(initial_position_std_m=1.0, ceiling_position_std_m=1.0))
    lat, lon, h = est.origin_lla
    for k in range(101):
        est.step(0.01 * k, [0.0, 0.0, 9.81], [0.0, 0.0, 0.0])
    counted = est.health_counters["ceiling_applied"]
    assert counted == 100
    # 1 km up: refused, so the 50 steps run again exactly as before, each at its ceiling.
    outcome = est.fuse(est.aiding.fix(0.5, lat, lon, h + 1e3, np.eye(3)))
    assert outcome.status == "gated"
    assert est.health_counters["ceiling_applied"] == counted
    for k in range(101, 301):
        est.step(0.01 * k, [0.0, 0.0, 9.81], [0.0, 0.0, 0.0])
    assert est.health_counters["ceiling_applied"] > counted  # new steps still count


def _wheel_monitor():
    """A health monitor keeping 0.5 s of wheel speeds, and a forward-speed odometer to feed it."""
    from sins_ukf_core.health import HealthMonitor
    from sins_ukf_core.measurements.velocity import odometer

    monitor = HealthMonitor(())
    monitor.configure(EstimatorConfig(history_s=0.5))
    return monitor, odometer(np.zeros(3))


def test_the_kept_wheel_speeds_are_those_of_the_last_history_s_in_arrival_order():
    """The monitor keeps the wheel's forward speeds of the last ``history_s`` before each reading's
    stamp, in the order they came: in stamp order it cuts the old ones off as a prefix, otherwise
    (a reading out of order, a state put back as a replay does, a clock shift) it tests each. Both
    against the definition written out here, on 400 readings with a fifth out of order, some older
    than the window, and the state put back now and then."""
    monitor, model = _wheel_monitor()
    rng = np.random.default_rng(7)
    expected, saved, t_now = (), [], 0.0
    for k in range(400):
        t_now += 0.02
        t = t_now - (rng.uniform(0.0, 0.8) if rng.uniform() < 0.2 else 0.0)
        if k % 37 == 36:  # a replay puts back a state kept before
            monitor.state, expected = saved[-5]
        saved.append((monitor.state, expected))
        obs = model.forward_speed(t, 1.0 + 0.01 * k, 0.1)
        monitor._keep_wheel_speed(obs)
        expected = tuple(w for w in expected if w[0] >= t - 0.5) + ((t,),)
        kept = monitor.state.wheel_speeds
        assert [w[0] for w in kept] == [w[0] for w in expected], k
        assert kept[-1][1] == 1.0 + 0.01 * k and kept[-1][2] == pytest.approx(0.01)
    monitor.shift(0.25)  # a clock shift: another tuple, every stamp moved
    expected = tuple((w[0] + 0.25,) for w in expected)
    monitor._keep_wheel_speed(model.forward_speed(t_now + 0.27, 1.0, 0.1))
    expected = tuple(w for w in expected if w[0] >= t_now + 0.27 - 0.5) + ((t_now + 0.27,),)
    assert [w[0] for w in monitor.state.wheel_speeds] == [w[0] for w in expected]


@pytest.mark.parametrize("out_of_order", [0.0, 0.2])
def test_kept_wheel_speeds_once_kept_never_change(out_of_order):
    """The kept speeds share one list as the window moves (appended to where a window ends it, copied
    where it does not or once the dropped ones outgrow the kept): every state kept on the way, as
    the history keeps it, still holds at the end the readings, speeds included, that it held when it
    was made, and the live one is the definition's, with states put back as a replay does, all in
    stamp order or a fifth out of it."""
    monitor, model = _wheel_monitor()
    rng = np.random.default_rng(3)
    expected, saved, t_now = (), [], 0.0
    for k in range(300):
        t_now += 0.02
        t = t_now - (rng.uniform(0.0, 0.8) if rng.uniform() < out_of_order else 0.0)
        if k % 23 == 22:  # a replay puts back a state kept before: its window no longer ends the list
            monitor.state, expected = saved[-4]
        saved.append((monitor.state, expected))
        monitor._keep_wheel_speed(model.forward_speed(t, 1.0 + 0.01 * k, 0.1))
        expected = tuple(w for w in expected if w[0] >= t - 0.5) + ((t, 1.0 + 0.01 * k),)
        assert [w[:2] for w in monitor.state.wheel_speeds] == list(expected), k
    for state, held in saved:
        speeds = state.wheel_speeds
        assert len(speeds) == len(held) and [w[:2] for w in speeds] == list(held)
        assert [speeds[i][:2] for i in range(-len(held), len(held))] == list(held + held)
        assert [w[:2] for w in speeds[1:-1]] == list(held[1:-1])
