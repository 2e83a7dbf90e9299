"""The self-aiding's parameters that the manual says change at run time (``zupt_enabled``,
``zupt_std_m_s``, the detector's, the gravity tilt's, NHC's) do, through
:meth:`Estimator.configure` (what ``ros2 param set`` calls); and a change that leaves the
stationarity detector's settings alone keeps its window, still run and levelled reference of
rest, so the run is the one without the change."""

from __future__ import annotations

import dataclasses

import numpy as np
from test_stance import _config, _turning_in_place

from sins_ukf_core.estimator import Estimator


def _run(config, imu_data, change_at: int | None = None, **change) -> Estimator:
    """The estimator over ``imu_data``, ``configure`` given ``config`` with ``change`` before
    reading ``change_at``."""
    est = Estimator(config)
    for k, t in enumerate(imu_data.t):
        if k == change_at:
            est.configure(dataclasses.replace(config, **change))
        est.step(t, imu_data.accel_b[k], imu_data.gyro_b[k])
    return est


def test_zero_motion_updates_turned_on_at_run_time_are_made():
    trajectory, imu_data = _turning_in_place(duration_s=12.0)
    config = _config(trajectory, imu_data, zupt_enabled=False, zaru_enabled=False)
    late = len(imu_data.t) // 2
    est = _run(config, imu_data, late, zupt_enabled=True, zaru_enabled=True)
    # the pauses after the change: 0.5 s of each 4.5 s stride at 200 Hz, about 100 readings each
    assert est.aiding_counters["zero_velocity"]["applied"] > 100
    assert est.aiding_counters["zero_angular_rate"]["applied"] > 0
    off = _run(config, imu_data)
    assert "zero_velocity" not in off.aiding_counters or off.aiding_counters["zero_velocity"]["applied"] == 0


def test_a_new_zupt_std_applies_at_once():
    trajectory, imu_data = _turning_in_place(duration_s=12.0)
    config = _config(trajectory, imu_data)
    late = len(imu_data.t) // 2
    tight = _run(config, imu_data, late, zupt_std_m_s=1e-4)
    loose = _run(config, imu_data, late, zupt_std_m_s=1.0)
    velocity_std = {name: np.sqrt(np.diag(est.p)[3:6]).max() for name, est in
                    (("tight", tight), ("loose", loose))}
    # the run ends in a pause: its velocity std the ZUPT's own order
    assert velocity_std["tight"] < 0.01 < velocity_std["loose"], velocity_std


def test_a_change_that_leaves_the_detector_alone_keeps_its_state():
    """The same settings given again mid-run (a ``ros2 param set`` of an unrelated value, or of
    the same one): the run without it, the still run, the ZARU's confirmation and the levelled rest
    rate kept (rebuilding the detector would start its window afresh: fewer updates). Every count
    the same; the state to rounding, not bit for bit: ``configure`` rebuilds the model and its
    compiled step, after which the state differs in its last bits (measured: 1e-14 of a
    quaternion, 1e-9 m of a 6e6 m ECEF position; the same before the self-aiding took changes)."""
    trajectory, imu_data = _turning_in_place(duration_s=12.0)
    config = _config(trajectory, imu_data, stationary_sizing="noise")
    alone = _run(config, imu_data)
    # in the second stride's pause (2 s of rest, then 0.5 s pauses every 4.5 s: 6.5-7.0 s)
    during_pause = int(np.searchsorted(imu_data.t, imu_data.t[0] + 6.6))
    changed = _run(config, imu_data, during_pause, nhc_std_m_s=list(config.nhc_std_m_s))
    assert changed.aiding_counters == alone.aiding_counters
    np.testing.assert_allclose(changed.x, alone.x, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(changed.p, alone.p, rtol=1e-9, atol=1e-12 * np.abs(alone.p).max())



def test_a_new_site_rebuilds_the_detector_with_its_gravity():
    """The detector's ``|a| - g`` is the site's normal gravity where static levelling does not
    replace it with its measured one (``stationary_sizing`` given, as the foot's): a run-time change
    of latitude or height (nothing else) rebuilds it with the new site's (it kept the old site's
    before), and the same settings given again keep the very detector. 9.7803 m/s^2 at the
    equator at sea level, 9.8322 at a pole; about 3.1 mm/s^2 less 1 km up."""
    trajectory, imu_data = _turning_in_place(duration_s=4.0)
    config = _config(trajectory, imu_data, initial_latitude_deg=0.0, initial_height_m=0.0,
                     stationary_sizing="given")
    half = len(imu_data.t) // 2
    at_equator = _run(config, imu_data).self_aiding.stationary.gravity_m_s2
    at_pole = _run(config, imu_data, half, initial_latitude_deg=90.0).self_aiding.stationary.gravity_m_s2
    higher = _run(config, imu_data, half, initial_height_m=1000.0).self_aiding.stationary.gravity_m_s2
    assert abs(at_equator - 9.7803) < 1e-3 and abs(at_pole - 9.8322) < 1e-3, (at_equator, at_pole)
    assert 2.5e-3 < at_equator - higher < 3.5e-3, at_equator - higher
    est = Estimator(config)
    for k, t in enumerate(imu_data.t):
        if k == half:
            before = est.self_aiding.stationary
            est.configure(dataclasses.replace(config, initial_latitude_deg=0.0))
            assert est.self_aiding.stationary is before
        est.step(t, imu_data.accel_b[k], imu_data.gyro_b[k])
