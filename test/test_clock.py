"""Time as a sensor (sins_ukf_core/clock.py): IMU stamps off the timeline held and decided by the
next readings (an outlier refused as clock_jump, a clock step re-based, a true gap stepped as a
gap), aiding sources whose clocks jump, readings missing from the IMU's timeline, and an overflow
in a late observation's replay counted once. The IMU runs on the simulator's manoeuvring
trajectory at 200 Hz (varying acceleration and rotation), the default 21-state filter."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from test_aiding import config_for, fixes_as_observations
from test_estimator import level_imu, started_estimator

from sins_ukf_core.config import EstimatorConfig
from sins_ukf_core.estimator import Estimator
from sins_ukf_core.sim.aiding import GnssReceiver
from sins_ukf_core.sim.imu import SimulatedImu
from sins_ukf_core.sim.trajectory import Manoeuvring

RATE_HZ = 200.0
DURATION_S = 6.0
K = 400  # the fault comes after this reading (2 s in)
N = EstimatorConfig().clock_confirm_readings


@pytest.fixture(scope="module")
def motion():
    trajectory = Manoeuvring(duration_s=DURATION_S + 1.0)
    imu_data = SimulatedImu(mode="real", seed=1).generate(trajectory, DURATION_S, output_rate_hz=RATE_HZ)
    return trajectory, imu_data


def readings(imu_data):
    """(stamp, accel, gyro, arrival): the stream as it was, arrival on the true time."""
    return [(float(t), imu_data.accel_b[k], imu_data.gyro_b[k], float(t)) for k, t in enumerate(imu_data.t)]


def feed(est: Estimator, stream, arrival: bool) -> list[str]:
    return [est.step(t, a, g, arrival_s=s if arrival else None).status for t, a, g, s in stream]


def counted(est: Estimator) -> dict[str, int]:
    return {k: v for k, v in est.counters.items() if v}


def clean_run(motion):
    trajectory, imu_data = motion
    est = Estimator(config_for(trajectory, imu_data))
    statuses = feed(est, readings(imu_data), arrival=True)
    return est, statuses


# --- IMU: a single outlier ---------------------------------------------------------------------
@pytest.mark.parametrize("arrival", [True, False], ids=["arrival", "stamps-only"])
@pytest.mark.parametrize("offset_s", [1.0, 2.0, 1e6, -5.0, -3600.0])
def test_a_single_outlier_stamp_is_refused_and_touches_nothing(motion, offset_s, arrival):
    trajectory, imu_data = motion
    clean, clean_statuses = clean_run(motion)
    stream = readings(imu_data)
    t_next = stream[K + 1][0]
    # Stamped offset_s from where it belongs (between readings K and K + 1), received in its place.
    outlier = (t_next + offset_s, stream[K + 1][1], stream[K + 1][2], stream[K][0] + 0.5 / RATE_HZ)
    est = Estimator(config_for(trajectory, imu_data))
    statuses = feed(est, stream[:K + 1], arrival)
    x, p = est.x, est.p
    assert feed(est, [outlier], arrival) == ["held"]
    assert est.x is x and est.p is p and est.held_readings == 1
    statuses += feed(est, stream[K + 1:], arrival)
    assert counted(est) == {"clock_jump": 1}
    assert statuses == clean_statuses  # every good reading stepped, none lost but the outlier
    np.testing.assert_array_equal(est.x, clean.x)  # as if it had never come, to the bit
    np.testing.assert_array_equal(est.p, clean.p)


@pytest.mark.parametrize("offset_s", [2.0, -5.0])
def test_a_reading_stamped_off_its_slot_is_a_clock_jump_not_also_a_missed_reading(motion, offset_s):
    """Reading K + 1 itself stamped wrong (its slot on the timeline then holds nothing): it came, and
    was refused as clock_jump; it is not counted missing as well (once per reading)."""
    trajectory, imu_data = motion
    stream = readings(imu_data)
    t, accel, gyro, arrival = stream[K + 1]
    est = Estimator(config_for(trajectory, imu_data))
    feed(est, stream[:K + 1], True)
    assert feed(est, [(t + offset_s, accel, gyro, arrival)], True) == ["held"]
    feed(est, stream[K + 2:], True)
    assert counted(est) == {"clock_jump": 1}


def test_an_outlier_closer_than_clock_jump_s_behind_is_stale_as_before(motion):
    trajectory, imu_data = motion
    clean, _ = clean_run(motion)
    stream = readings(imu_data)
    est = Estimator(config_for(trajectory, imu_data))
    feed(est, stream[:K + 1], True)
    assert est.step(stream[K][0] - 0.5, stream[K][1], stream[K][2]).reason == "stale_stamp"
    feed(est, stream[K + 1:], True)
    assert counted(est) == {"stale_stamp": 1}
    np.testing.assert_array_equal(est.x, clean.x)


def test_outliers_off_both_timelines_are_each_refused_and_never_wedge(motion):
    trajectory, imu_data = motion
    clean, clean_statuses = clean_run(motion)
    stream = readings(imu_data)
    est = Estimator(config_for(trajectory, imu_data))
    statuses = feed(est, stream[:K + 1], True)
    # Three stamps each off the timeline and off each other's: each refused by the next.
    for offset in (50.0, -70.0, 1e6):
        t, accel, gyro, arrival = stream[K]
        assert est.step(t + offset, accel, gyro, arrival_s=arrival).status == "held"
    statuses += feed(est, stream[K + 1:], True)
    assert counted(est) == {"clock_jump": 3}
    assert statuses == clean_statuses
    np.testing.assert_array_equal(est.x, clean.x)


# --- IMU: a jump that stays --------------------------------------------------------------------
def _jumped(stream, offset_s: float):
    return stream[:K + 1] + [(t + offset_s, a, g, s) for t, a, g, s in stream[K + 1:]]


@pytest.mark.parametrize(("offset_s", "arrival"), [
    (5.0, True),        # an NTP step forward: the receive clock did not jump
    (-5.0, True),       # an NTP step back
    (-3600.0, False),   # two recordings one after the other, stamps only: back by an hour, and stay
    (-3600.0, True),
])
def test_a_clock_step_that_stays_is_rebased_keeping_the_state(motion, offset_s, arrival):
    trajectory, imu_data = motion
    clean, clean_statuses = clean_run(motion)
    est = Estimator(config_for(trajectory, imu_data))
    statuses = feed(est, _jumped(readings(imu_data), offset_s), arrival)
    assert counted(est) == {"clock_rebased": 1}
    # Held while in doubt, then stepped: nothing lost, nothing refused.
    assert statuses[K + 1:K + 1 + N] == ["held"] * N and statuses[K + 1 + N] == "rebased"
    assert statuses[:K + 1] + statuses[K + 2 + N:] == clean_statuses[:K + 1] + clean_statuses[K + 2 + N:]
    assert est.t == pytest.approx(clean.t + offset_s, abs=1e-9)
    # Nothing propagated over the jump: the same navigation as without it (the re-based interval
    # is the median period, equal to the true one to rounding; 5 s of propagation would be metres).
    np.testing.assert_allclose(est.solution().r_e, clean.solution().r_e, rtol=0, atol=1e-6)
    np.testing.assert_allclose(est.solution().v_e, clean.solution().v_e, rtol=0, atol=1e-7)
    np.testing.assert_allclose(est.p, clean.p, rtol=1e-6, atol=1e-15)


def test_a_forward_jump_that_stays_without_arrival_times_is_a_gap(motion):
    trajectory, imu_data = motion
    est = Estimator(config_for(trajectory, imu_data))
    statuses = feed(est, _jumped(readings(imu_data), 5.0), arrival=False)
    assert counted(est) == {"reinitialised": 1, "missed_readings": 1000}  # 5 s at 200 Hz
    assert statuses[K + 1:K + 1 + N] == ["held"] * N and statuses[K + 1 + N] == "reinitialised"
    assert set(statuses[K + 2 + N:]) == {"updated"}


def test_a_true_gap_seen_by_the_arrival_clock_reinitialises_at_once(motion):
    trajectory, imu_data = motion
    stream = readings(imu_data)
    gap = 5.0
    resumed = [(t + gap, a, g, s + gap) for t, a, g, s in stream[K + 1:]]
    est = Estimator(config_for(trajectory, imu_data))
    statuses = feed(est, stream[:K + 1] + resumed, arrival=True)
    assert counted(est) == {"reinitialised": 1, "missed_readings": 1000}  # 5 s at 200 Hz
    assert statuses[K + 1] == "reinitialised" and set(statuses[K + 2:]) == {"updated"}


def test_a_gap_in_a_stream_played_fast_is_a_gap_not_a_clock_step(motion):
    # Played twenty times as fast (a bag at rate 20, a burst): a 5 s gap arrives 0.25 s later, too
    # soon for the receive clock to tell it from a clock step, so it is the gap it may be.
    trajectory, imu_data = motion
    stream = [(t, a, g, s / 20.0) for t, a, g, s in readings(imu_data)]
    resumed = [(t + 5.0, a, g, s + 0.25) for t, a, g, s in stream[K + 1:]]
    est = Estimator(config_for(trajectory, imu_data))
    statuses = feed(est, stream[:K + 1] + resumed, arrival=True)
    assert counted(est) == {"reinitialised": 1, "missed_readings": 1000}
    assert statuses[K + 1] == "reinitialised"


# --- aiding sources ----------------------------------------------------------------------------
def aided_run(motion, stamp_offset, delay_s: float = 0.0):
    """The stream with 2 Hz fixes, each received ``delay_s`` after its true time, stamped
    ``stamp_offset(i)`` from it; the estimator and each fix's FuseResult."""
    trajectory, imu_data = motion
    est = Estimator(config_for(trajectory, imu_data))
    fixes = fixes_as_observations(est, GnssReceiver(rate_hz=2.0).fixes(trajectory, DURATION_S, seed=3))
    fixes = [f for f in fixes if f.t > 0.0]
    results, i = [], 0
    for t, a, g, s in readings(imu_data):
        while i < len(fixes) and fixes[i].t + delay_s <= t:
            fix = fixes[i]
            results.append(est.fuse(dataclasses.replace(fix, t=fix.t + stamp_offset(i))))
            i += 1
        est.step(t, a, g, arrival_s=s)
    return est, results


def test_a_single_far_aiding_stamp_is_refused_and_touches_nothing(motion):
    clean, clean_results = aided_run(motion, lambda i: 0.0)
    for offset in (3600.0, -3600.0, 30.0):
        est, results = aided_run(motion, lambda i, offset=offset: offset if i == 2 else 0.0)
        assert results[2].reason == "clock_jump"
        counts = est.aiding_counters["gnss_position"]
        assert (counts["clock_jump"], counts["clock_rebased"]) == (1, 0)
        assert [r.status for r in results[3:]] == [r.status for r in clean_results[3:]]
        assert counts["applied"] == clean.aiding_counters["gnss_position"]["applied"] - 1 == len(results) - 1
        # The fix it replaced is missing from this run, so compare with a run without it.
        without, _ = aided_run(motion, lambda i: 1e9 if i == 2 else 0.0)
        np.testing.assert_array_equal(est.x, without.x)
        np.testing.assert_array_equal(est.p, without.p)


def test_a_source_whose_clock_jumps_and_stays_is_rebased_and_again_when_it_comes_back(motion):
    jumped = lambda i: 3600.0 if 2 <= i <= 6 else 0.0  # noqa: E731
    est, results = aided_run(motion, jumped)
    counts = est.aiding_counters["gnss_position"]
    # Fixes 2 and 3 refused; the third in a row (4) re-bases the source and is applied, so are the
    # next; back on its old clock (7), refused twice, then re-based back at the third (9).
    refused = {2, 3, 7, 8}
    assert [r.reason for r in results] == [("clock_jump" if i in refused else None) for i in range(12)]
    assert len(results) == 12 and counts["received"] == 12
    assert (counts["clock_jump"], counts["clock_rebased"]) == (4, 2)
    assert counts["applied"] + counts["recovered"] == 12 - len(refused) and counts["gated"] == 0
    assert est.source_clocks["gnss_position"].offset_s == pytest.approx(0.0, abs=0.01)
    # As a run without the four refused fixes, but for the re-based stamps' few ms (within 3 cm).
    without, _ = aided_run(motion, lambda i: 1e9 if i in refused else 0.0)
    assert without.aiding_counters["gnss_position"]["clock_rebased"] == 0
    assert np.linalg.norm(est.solution().r_e - without.solution().r_e) < 0.03


def test_an_honest_late_fix_is_never_taken_for_a_clock_jump(motion):
    est, results = aided_run(motion, lambda i: 0.0, delay_s=0.8)  # history_s is 1 s
    counts = est.aiding_counters["gnss_position"]
    assert counts["applied_late"] == counts["received"] == len(results) >= 10
    est, results = aided_run(motion, lambda i: 0.0, delay_s=1.5)  # older than the history
    counts = est.aiding_counters["gnss_position"]
    assert counts["too_old"] == counts["received"] == len(results) >= 9
    assert counts["clock_jump"] == counts["clock_rebased"] == 0


# --- missed readings ---------------------------------------------------------------------------
@pytest.mark.parametrize("rate_hz", [200.0, 819.2])
@pytest.mark.parametrize("jitter", [0.0, 0.2])
def test_missed_readings_are_counted_exactly_against_the_median_period(rate_hz, jitter):
    period = 1.0 / rate_hz
    # Each stamp within +-jitter periods of its sample time (intervals 1 +- 2 jitter periods).
    k = np.arange(2000)
    stamps = 1.0 + period * (k + np.random.default_rng(7).uniform(-jitter, jitter, k.size))
    dropped = {100, 200, 201, 202, 500, *range(900, 910), 1500}
    refused = {300, 301, 1200}  # they came (NaN): refused for themselves, not missed
    est = Estimator(EstimatorConfig(**started_config()))
    f_b, w_b = level_imu()
    for k, t in enumerate(stamps):
        if k in dropped:
            continue
        est.step(float(t), [math.nan, 0.0, 0.0] if k in refused else f_b, w_b)
    assert est.counters["non_finite"] == len(refused)
    assert est.counters["missed_readings"] == len(dropped)
    assert est.imu_period.period_s == pytest.approx(period, rel=0.05 + jitter)


@pytest.mark.parametrize(("dropped", "refused"), [
    ({3, 4, 17, *range(22, 26)}, {10}),  # before the period is known: counted when it is
    # a flood: 84 % shed, 8 kept in 50, from the 100th reading on (the period known from the
    # stamps' span by then: a run of 42 missing rounded right; the first window's median, a few %
    # off, would not be, and a flood from the 40th is over-counted by 2 %)
    ({k for k in range(100, 2950) if k % 50 >= 8}, set()),
])
def test_missed_readings_are_counted_exactly_early_and_in_a_flood(dropped, refused):
    period = 1.0 / 819.2
    k = np.arange(3000)
    stamps = 1.0 + period * (k + np.random.default_rng(5).uniform(-0.2, 0.2, k.size))
    est = Estimator(EstimatorConfig(**started_config()))
    f_b, w_b = level_imu()
    for j, t in enumerate(stamps):
        if j not in dropped:
            est.step(float(t), [math.nan, 0.0, 0.0] if j in refused else f_b, w_b)
    assert est.counters["missed_readings"] == len(dropped)
    assert est.imu_period.period_s == pytest.approx(period, rel=0.25)


def test_a_new_rate_is_learnt_within_a_window():
    est = Estimator(EstimatorConfig(**started_config()))
    f_b, w_b = level_imu()
    stamps = [1.0 + k / 200.0 for k in range(200)] + [2.0 + k / 100.0 for k in range(1, 200)]
    for t in stamps:
        est.step(t, f_b, w_b)
    # The window that shows it counts one missed reading an interval, then no more.
    assert est.imu_period.period_s == pytest.approx(0.01)
    assert 0 < est.counters["missed_readings"] <= 2 * est.imu_period.WINDOW


def test_jitter_alone_counts_nothing():
    period = 1.0 / 819.2
    k = np.arange(3000)
    stamps = 1.0 + period * (k + np.random.default_rng(3).uniform(-0.2, 0.2, k.size))
    est = Estimator(EstimatorConfig(**started_config()))
    f_b, w_b = level_imu()
    for t in stamps:
        est.step(float(t), f_b, w_b)
    assert est.counters["missed_readings"] == 0


def started_config():
    from test_estimator import START
    return START


# --- a replay's overflow is counted once ----------------------------------------------------------
def test_an_overflow_in_a_replay_counts_the_observation_once(monkeypatch):
    est, f_b, w_b = started_estimator(filter_states=21)
    for k in range(2, 40):
        est.step(1.0 + 0.01 * k, f_b, w_b)
    x, p, t = est.x, est.p, est.t
    sol = est.solution()
    late = est.aiding.fix(t - 0.2, *sol.lla, np.eye(3))
    advance, calls = est._advance, []

    def overflowing(*args):  # the re-run's second step overflows (finite input, inf out)
        calls.append(1)
        return None if len(calls) == 2 else advance(*args)

    monkeypatch.setattr(est, "_advance", overflowing)
    result = est.fuse(late)
    assert (result.status, result.reason) == ("rejected", "numerical")
    assert len(calls) == 2  # the late fix was applied in the first re-run step, then the overflow
    counts = est.aiding_counters["gnss_position"]
    # received 1, one outcome (numerical): not applied, applied_late or gated as well
    assert {k: v for k, v in counts.items() if v} == {"received": 1, "numerical": 1}
    assert est.x is x and est.p is p and est.t == t


# --- through the node's runner: counted where the operator looks -------------------------------
def _runner_readings(n: int, jump_at: int, jump_s: float, dropped=()):
    """Still readings at 100 Hz (level, stamps in ns from 1000 s), stamps ``jump_s`` on from
    ``jump_at``, received on the true time; ``dropped`` never sent."""
    from sins_ukf_ros import conversions as cv
    f_b, w_b = level_imu()
    out = []
    for k in range(n):
        if k in dropped:
            continue
        stamp_ns = 1_000_000_000_000 + k * 10_000_000 + (round(jump_s * 1e9) if k >= jump_at else 0)
        out.append(cv.ImuReading(0.0, f_b, w_b, None, "imu_link", stamp_ns, receive_s=5.0 + k * 0.01))
    return out


def _run_runner(readings_, **config):
    from sins_ukf_ros.diagnostics import DiagnosticsReport
    from sins_ukf_ros.runner import EstimatorRunner
    runner = EstimatorRunner(EstimatorConfig(**started_config(), **config))
    results = [runner.process_reading(r) for r in readings_]
    values = dict(DiagnosticsReport(runner, clock=lambda: 1.0).report()[2])
    return runner, results, values


def test_the_runner_passes_receive_times_and_counts_a_clock_step_once():
    runner, results, values = _run_runner(_runner_readings(300, 150, 3600.0))
    statuses = [r.status for r in results]
    assert statuses.count("held") == N and statuses.count("rebased") == 1
    assert runner.event_counts()["clock_rebased"] == 1 and runner.event_counts()["reinitialised"] == 0
    assert sum(runner.rejection_counts().values()) == 0
    assert runner.counters["received"] == runner.counters["processed"] == 300
    assert runner.counters["published"] == 300 - N  # the held ones' outputs: superseded by the one after
    assert values["clock re-basings"] == "1" and values["held (suspected clock jump)"] == "0"
    assert values["stepped after a hold (no odometry of their own)"] == str(N)


def test_the_runner_counts_a_refused_outlier_and_missed_readings():
    readings_ = _runner_readings(300, 10**9, 0.0, dropped={100, 101, 250})
    outlier = dataclasses.replace(readings_[149], stamp_ns=readings_[149].stamp_ns + 2 * 10**9)
    runner, results, values = _run_runner(readings_[:150] + [outlier] + readings_[150:])
    assert runner.rejection_counts()["clock_jump"] == 1 and values["rejected: clock_jump"] == "1"
    assert runner.event_counts()["missed_readings"] == 3 and values["missed readings"] == "3"
    assert runner.counters["received"] == runner.counters["processed"] + 1 == 298
    assert [r.status for r in results].count("held") == 1


def test_a_bags_log_time_travels_with_its_reading_to_the_stepping_process():
    from sins_ukf_ros.bags.pipeline import _pack_readings, _unpack_readings
    readings_ = _runner_readings(3, 10**9, 0.0)
    assert [r.receive_s for r in _unpack_readings(_pack_readings(readings_))] == [5.0, 5.01, 5.02]


# --- the caller's buffers ----------------------------------------------------------------------
def _fed_through(est: Estimator, stream, fixes, r: np.ndarray, reuse: bool) -> None:
    """``stream`` stepped with the reading covariance ``r`` and the late ``fixes`` fused as they
    come in; ``reuse``: as a driver loop does, every reading and covariance passed in one buffer
    each, overwritten after the call (here with NaN: whatever the estimator kept by reference would
    go NaN)."""
    accel, gyro, cov, i = np.empty(3), np.empty(3), np.empty((6, 6)), 0
    for t, a, g, s in stream:
        while i < len(fixes) and fixes[i].t + 0.3 <= s:
            est.fuse(fixes[i])
            i += 1
        if not reuse:
            est.step(t, a.copy(), g.copy(), r.copy(), arrival_s=s)
            continue
        accel[:], gyro[:], cov[:] = a, g, r
        est.step(t, accel, gyro, cov, arrival_s=s)
        accel[:], gyro[:], cov[:] = np.nan, np.nan, np.nan


@pytest.mark.parametrize("settings", [{}, {"imu_rotation_rpy_deg": [0.0, 0.0, 1e-9]},
                                      {"zupt_enabled": True, "gravity_continuous_mode": "always"}],
                         ids=["plain", "mounting", "self-aiding"])
def test_the_estimator_keeps_no_reference_to_the_callers_buffers(motion, settings):
    """A reading, its covariance and the readings held over a clock step (the held path, whose
    readings a mounting turns again at release) or kept for the late fixes' replays (history) or
    for the self-aiding's windows are the estimator's own: a caller that refills one buffer per
    reading gets bit for bit what fresh arrays give."""
    trajectory, imu_data = motion
    r = np.diag(np.r_[np.full(3, 0.02**2), np.full(3, 0.001**2)])
    runs = []
    for reuse in (False, True):
        est = Estimator(dataclasses.replace(config_for(trajectory, imu_data), **settings))
        fixes = fixes_as_observations(est, GnssReceiver(rate_hz=2.0).fixes(trajectory, DURATION_S, seed=3))
        _fed_through(est, _jumped(readings(imu_data), -5.0), [f for f in fixes if f.t > 0.0], r, reuse)
        runs.append(est)
    fresh, reused = runs
    assert fresh.counters["clock_rebased"] == 1 and fresh.aiding_counters["gnss_position"]["applied_late"] > 5
    assert counted(reused) == counted(fresh)
    np.testing.assert_array_equal(reused.x, fresh.x)
    np.testing.assert_array_equal(reused.p, fresh.p)
