"""bench/car_lag.py: the GNSS time offset and the odometer scale from the fixes' own speed against
the wheel speed, on a synthetic drive with a known offset and scale (no truth file in the tool)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
from car_lag import fit


def test_the_offset_and_the_scale_of_a_synthetic_drive_are_found():
    """A speed that varies (10 +- 3 m/s over 20 s periods) along a curving path; fixes at 10 Hz
    stamped 0.12 s before the instant they hold, with 0.3 m of slowly varying error and 2 cm of
    white noise; wheel speeds at 89 Hz reading 2 % low: the fit finds 0.12 s and 1.02."""
    rng = np.random.default_rng(3)
    t_fine = np.arange(0.0, 60.0, 0.001)
    speed = 10.0 + 3.0 * np.sin(2 * np.pi * t_fine / 20.0)
    heading = 0.2 * np.sin(2 * np.pi * t_fine / 30.0)
    path = np.cumsum(np.c_[speed * np.cos(heading), speed * np.sin(heading)], axis=0) * 0.001
    t_fix = np.arange(1.0, 59.0, 0.1)
    held = t_fix + 0.12
    p = np.c_[np.interp(held, t_fine, path[:, 0]), np.interp(held, t_fine, path[:, 1]), np.zeros_like(held)]
    p[:, :2] += 0.3 * np.sin(2 * np.pi * t_fix[:, None] / 40.0 + np.array([0.0, 1.0]))
    p[:, :2] += rng.normal(0.0, 0.02, (len(t_fix), 2))
    t_wheel = np.arange(0.5, 59.5, 1.0 / 89.0)
    v_wheel = np.interp(t_wheel, t_fine, speed) / 1.02
    tau, scale, rms = fit(t_fix, p, t_wheel, v_wheel, 0.5, np.round(np.arange(-0.5, 0.5001, 0.01), 2))
    assert abs(tau - 0.12) < 0.015, tau
    assert abs(scale - 1.02) < 0.002, scale
    assert rms < 0.1, rms
