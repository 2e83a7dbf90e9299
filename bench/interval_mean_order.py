"""Readings that are interval means: the order in dt of processing them as such and as samples.

    .venv/bin/python bench/interval_mean_order.py [--duration 60]

An IMU that outputs the mean rate and specific force over the interval ending at each stamp
(delta-angle and delta-velocity over dt) read exactly (``sim.trajectory.interval_means``):

1. the ``second_order`` integration alone (``sins_ukf_core.mechanization.integrate``) on the
   manoeuvring trajectory (``--duration`` s), the means fed as means
   (``integrate.interval_mean_bounds``) and as point samples: final position error at 25 to
   200 Hz and the ratio of each halving of dt (test/test_interval_mean.py measures the same on
   fast coning); and the same on stamps jittered by +-5 % of dt, with the line's slope also from
   the true interval lengths (which the estimator does not have);
2. each formulation's filter in its default configuration, nearly-exact noise settings (those of
   bench/mechanization_order.py), on the manoeuvring trajectory, ``imu_output: interval_mean`` and
   ``sampled``: the same.

Figures are printed as markdown tables; docs/mechanization.md quotes them.
"""

from __future__ import annotations

import argparse
import itertools

import numpy as np
from mechanization_order import FORMULATIONS, NEARLY_EXACT, ratio, start_config

from sins_ukf_core.estimator import Estimator
from sins_ukf_core.mechanization import integrate
from sins_ukf_core.sim.trajectory import Manoeuvring, interval_means

OUTPUTS = ("interval_mean", "sampled")


def readings(trajectory, rate_hz: float, duration_s: float, jitter: float = 0.0):
    """The truth at stamps ``-dt, 0, dt, ...`` (after the first two, each moved by a uniform draw
    of ``+-jitter / 2`` of ``dt``, seed 1) and its interval means ``(N, 6)`` ending there."""
    n = round(duration_s * rate_hz)
    moved = jitter * np.random.default_rng(1).uniform(-0.5, 0.5, n)
    t = (np.arange(-1, n + 1) + np.concatenate(([0.0, 0.0], moved))) / rate_hz
    f_b, w_ib_b = interval_means(trajectory, t)
    return trajectory.truth(t), np.concatenate((f_b, w_ib_b), axis=-1)


def kernel_error_m(trajectory, output: str, rate_hz: float, duration_s: float, jitter: float = 0.0) -> float:
    """``output``: ``interval_mean``, ``sampled``, or ``true_lengths`` (interval means with the
    line's slope from the true interval lengths, ``(y - y_before) / ((dt + dt_before) / 2)``)."""
    truth, y = readings(trajectory, rate_hz, duration_s, jitter)
    r, v, q = truth.r_e[1], truth.v_e[1], truth.q_eb[1]
    for k in range(2, len(y)):
        dt, dt_before = truth.t[k] - truth.t[k - 1], truth.t[k - 1] - truth.t[k - 2]
        if output == "interval_mean":
            x0, x1 = integrate.interval_mean_bounds(y[k - 1], y[k])
        elif output == "true_lengths":
            half = (y[k] - y[k - 1]) * (dt / (dt + dt_before))
            x0, x1 = y[k] - half, y[k] + half
        else:
            x0, x1 = y[k - 1], y[k]
        r, v, q = integrate.integrate("second_order", r, v, q, x0[:3], x1[:3], x0[3:], x1[3:], dt)
    return float(np.linalg.norm(r - truth.r_e[-1]))


def filter_error_m(trajectory, formulation: dict, output: str, rate_hz: float, duration_s: float) -> float:
    truth, y = readings(trajectory, rate_hz, duration_s)
    est = Estimator(start_config(truth, formulation | NEARLY_EXACT | {"imu_output": output}))
    est.initialize(truth.t[1], truth.r_e[1], truth.v_e[1], truth.q_eb[1], y[1, :3], y[1, 3:])
    for k in range(2, len(y)):
        est.step(truth.t[k], y[k, :3], y[k, 3:])
    return float(np.linalg.norm(est.solution().r_e - truth.r_e[-1]))


def row(name: str, errors: list[float]) -> str:
    cells = [f"{1000 * e:.4g} mm" for e in errors]
    ratios = [ratio(a, b) for a, b in itertools.pairwise(errors)]
    return f"| {name} | " + " | ".join(cells) + " | " + " / ".join(ratios) + " |"


def header(first: str, rates: tuple[float, ...]) -> list[str]:
    return [f"| {first} | " + " | ".join(f"{r:g} Hz" for r in rates) + " | ratios |",
            "|---" * (len(rates) + 2) + "|"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="manoeuvring run length, s")
    args = parser.parse_args()
    manoeuvring, rates = Manoeuvring(duration_s=max(args.duration, 1.0)), (25.0, 50.0, 100.0, 200.0)
    print("## The integration alone, exact interval means, final position error\n")
    lines = header("motion, means processed as", rates)
    for output in OUTPUTS:
        lines.append(row(f"manoeuvring {args.duration:g} s, {output}",
                         [kernel_error_m(manoeuvring, output, rate, args.duration) for rate in rates]))
    for output in ("interval_mean", "true_lengths", "sampled"):
        lines.append(row(f"the same, stamps jittered +-5 %, {output}",
                         [kernel_error_m(manoeuvring, output, rate, args.duration, 0.1) for rate in rates]))
    print("\n".join(lines))
    print(f"\n## The filters, manoeuvring {args.duration:g} s, exact interval means, final position error\n")
    lines = header("filter, imu_output", rates)
    for name, formulation in FORMULATIONS.items():
        for output in OUTPUTS:
            lines.append(row(f"{name}, {output}", [filter_error_m(manoeuvring, formulation, output, rate,
                                                                  args.duration) for rate in rates]))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
