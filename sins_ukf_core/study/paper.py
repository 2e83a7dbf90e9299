"""The paper's numbers, in one place: the report and the figures print ours beside these.

The paper is the Monte Carlo study this project reproduces: 50 independent runs in Matlab on an
AMD Turion X2 RM-76 laptop, the ADIS16354's noise, a uniformly accelerated motion in space of up
to 20 m/s^2, run length not stated. What it reports, key by key:

- ``growth``, ``growth_exponent``: with ideal sensors the 16-state filter's position RMSE grows
  with time like a quadratic parabola (double integration of white noise);
- ``rmse_ratio_real16_to_ideal16``: real sensors (eq. 7: scale factors, biases, noise) fed to the
  16-state filter make the position RMSE 5.38 times larger than ideal sensors do;
- ``rmse_ratio_real28_to_ideal16``: the 28-state filter on the same real sensors "comes close to
  the ideal accuracy" (no number: we expect a ratio close to 1);
- ``time_ratio_28_to_16``: and it is 2.64 times slower than the 16-state filter;
- ``e4_dt_s``, ``e4_rmse_m``, ``e4_time_s``: the sampling-time table (16 states, RK4 for the
  quaternion, Euler for the rest): position RMSE (m) and run time (s) at each sampling time (s);
- ``knee_dt_s``: its conclusion, about 10 ms (s) is the best sampling time: below it the noise
  dominates and a faster rate buys no accuracy.
"""

from __future__ import annotations

from typing import Any

__all__ = ["PAPER"]

PAPER: dict[str, Any] = {
    "growth": "quadratic",
    "growth_exponent": 2,
    "rmse_ratio_real16_to_ideal16": 5.38,
    "rmse_ratio_real28_to_ideal16": 'close to 1 ("comes close to the ideal accuracy")',
    "time_ratio_28_to_16": 2.64,
    "e4_dt_s": (0.001, 0.005, 0.0075, 0.01, 0.025, 0.05, 0.075, 0.1),
    "e4_rmse_m": (8.25, 8.27151, 8.2936, 8.3345, 9.2212, 9.3917, 9.9743, 13.692),
    "e4_time_s": (796.997, 145.048, 93.2016, 73.5560, 27.5085, 15.3071, 9.16272, 7.19581),
    "knee_dt_s": 0.01,
}
