"""The mechanization's measured cases: order in dt, and what unobservable sensor errors do.

    .venv/bin/python bench/mechanization_order.py [--duration 60] [--spin-s 10]

1. The interval integration alone (``sins_ukf_core.mechanization.integrate``) on the project's
   manoeuvring trajectory (``Manoeuvring``: turns, climbs, varying acceleration), exact readings
   at 100, 200 and 400 Hz: the final position and attitude error of each scheme.
2. Each formulation's filter in its default configuration, fed the same exact readings at 100 and
   200 Hz and told they are nearly exact (tiny measurement noise, a tight navigation prior; the
   sensor-error priors are the defaults): final position error, its 3-sigma bound, and the ratio
   of the errors (4 for second order, 2 for first).
3. A perfect sensor spinning at 8 and 20 rad/s for ``--spin-s`` seconds on the spot, no aiding:
   the attitude error of each configuration and its sensor-error estimates' largest distance from
   their prior mean (zero), in their own sigmas.

Figures are printed as markdown tables; docs/mechanization.md quotes them.
"""

from __future__ import annotations

import argparse

import numpy as np

from sins_ukf_core import earth
from sins_ukf_core import quaternion as quat
from sins_ukf_core.config import EstimatorConfig
from sins_ukf_core.estimator import Estimator
from sins_ukf_core.mechanization.integrate import SCHEMES, integrate
from sins_ukf_core.sim.trajectory import Manoeuvring, Truth

FORMULATIONS = {
    "input, 15 states": dict(imu_role="input", filter_states=15),
    "input, 21 states (default)": dict(imu_role="input", filter_states=21),
    "measurement, 16 states": dict(imu_role="measurement", filter_states=16),
    "measurement, 28 states": dict(imu_role="measurement", filter_states=28),
}
NEARLY_EXACT = dict(accel_noise_std_m_s2=1e-4, gyro_noise_std_rad_s=1e-6, initial_position_std_m=0.01,
                    initial_velocity_std_m_s=0.001, initial_attitude_std_deg=[0.001] * 3)
"""What the filter is told of noise-free readings: nearly exact readings and start (the
measurement formulation estimates the rates from the readings: a large measurement noise would
make them lag the truth)."""


def ratio(a: float, b: float) -> str:
    return f"{a / b:.2f}" if b > 0.0 else "-"


def attitude_error_deg(q_true: np.ndarray, q_est: np.ndarray) -> float:
    return float(np.degrees(np.linalg.norm(quat.log(quat.multiply(quat.conjugate(q_true), q_est)))))


def start_config(truth: Truth, extra: dict) -> EstimatorConfig:
    lat, lon, h = np.asarray(truth.lla[0])
    return EstimatorConfig(initial_latitude_deg=float(np.degrees(lat)),
                           initial_longitude_deg=float(np.degrees(lon)), initial_height_m=float(h), **extra)


def run_filter(truth: Truth, extra: dict) -> tuple[Estimator, int]:
    """The filter started at the truth and stepped through its exact readings; its rejections."""
    est = Estimator(start_config(truth, extra))
    est.initialize(truth.t[0], truth.r_e[0], truth.v_e[0], truth.q_eb[0], truth.f_b[0], truth.w_ib_b[0])
    refused = 0
    for k in range(1, len(truth.t)):
        refused += not est.step(truth.t[k], truth.f_b[k], truth.w_ib_b[k]).accepted
    return est, refused


def kernel_table(duration_s: float) -> list[str]:
    trajectory = Manoeuvring(duration_s=duration_s)
    rows = ["| scheme | 100 Hz | 200 Hz | 400 Hz | ratio 100/200 | ratio 200/400 |",
            "|---|---|---|---|---|---|"]
    for scheme in SCHEMES:
        errors = []
        for rate in (100.0, 200.0, 400.0):
            truth = trajectory.truth(np.arange(0.0, duration_s + 0.5 / rate, 1.0 / rate))
            r, v, q = truth.r_e[0], truth.v_e[0], truth.q_eb[0]
            for k in range(1, len(truth.t)):
                r, v, q = integrate(scheme, r, v, q, truth.f_b[k - 1], truth.f_b[k], truth.w_ib_b[k - 1],
                                    truth.w_ib_b[k], truth.t[k] - truth.t[k - 1])
                q = quat.normalize(q)
            errors.append((float(np.linalg.norm(r - truth.r_e[-1])), attitude_error_deg(truth.q_eb[-1], q)))
        cells = [f"{1000 * e:.2f} mm, {a:.1e} deg" for e, a in errors]
        rows.append(f"| {scheme} | " + " | ".join(cells)
                    + f" | {ratio(errors[0][0], errors[1][0])} | {ratio(errors[1][0], errors[2][0])} |")
    return rows


def filter_table(duration_s: float) -> list[str]:
    trajectory = Manoeuvring(duration_s=duration_s)
    rows = ["| filter | integrator | 100 Hz error (3 sigma) | 200 Hz error (3 sigma) | ratio |",
            "|---|---|---|---|---|"]
    for name, formulation in FORMULATIONS.items():
        for integrator in ("second_order", "study"):
            cells, errors = [], []
            for rate in (100.0, 200.0):
                truth = trajectory.truth(np.arange(0.0, duration_s + 0.5 / rate, 1.0 / rate))
                est, refused = run_filter(truth, formulation | NEARLY_EXACT | {"integrator": integrator})
                s = est.solution()
                error = float(np.linalg.norm(s.r_e - truth.r_e[-1]))
                errors.append(error)
                cells.append(f"{1000 * error:.2f} mm ({3000 * np.sqrt(np.trace(s.cov_r_e)):.0f} mm)"
                             + (f", {refused} refused" if refused else ""))
            rows.append(f"| {name} | {integrator} | " + " | ".join(cells)
                        + f" | {ratio(errors[0], errors[1])} |")
    return rows


def spinning_truth(rate_rad_s: float, duration_s: float, hz: float = 200.0) -> Truth:
    """A body at rest on the Earth turning at a constant ``rate_rad_s`` about a fixed body axis:
    ``q_nb(t) = q0 o exp(w t)``, ``f_b = -C_be g_e``, ``w_ib_b = w_eb_b + C_be omega_ie``."""
    lat, lon, h = np.radians(55.0), np.radians(37.0), 200.0
    r_e = earth.geodetic_to_ecef(lat, lon, h)
    q_en = quat.from_dcm(earth.dcm_ecef_from_enu(lat, lon))
    t = np.arange(0.0, duration_s + 0.5 / hz, 1.0 / hz)
    w_eb_b = rate_rad_s * np.array([0.8, 0.36, 0.48])
    q_eb = quat.multiply(q_en, quat.multiply(quat.from_rpy(0.1, -0.2, 0.5), quat.exp(np.outer(t, w_eb_b))))
    q_be = quat.conjugate(q_eb)
    n = len(t)
    f_b = quat.rotate(q_be, np.broadcast_to(-earth.gravity_ecef(r_e), (n, 3)))
    w_ib_b = w_eb_b + quat.rotate(q_be, np.broadcast_to(earth.OMEGA_IE_E, (n, 3)))
    return Truth(t, np.broadcast_to(r_e, (n, 3)), np.zeros((n, 3)), q_eb, f_b, w_ib_b)


def spin_table(duration_s: float) -> list[str]:
    configs = FORMULATIONS | {"measurement, 28 states, sensor_errors_from_imu (the paper's)":
                              dict(imu_role="measurement", filter_states=28, sensor_errors_from_imu=True)}
    rows = ["| filter | 8 rad/s: attitude error, sensor errors / sigma | 20 rad/s |", "|---|---|---|"]
    for name, config in configs.items():
        cells = []
        for rate in (8.0, 20.0):
            truth = spinning_truth(rate, duration_s)
            est, _ = run_filter(truth, config)
            s = est.solution()
            cell = f"{attitude_error_deg(truth.q_eb[-1], s.q_eb):.3f} deg"
            if s.sensor_errors is not None:
                sigma = np.sqrt(np.diagonal(s.covariance)[est.model.output_layout.error.sensor_errors])
                cell += f", {np.max(np.abs(s.sensor_errors) / sigma):.2f}"
            cells.append(cell)
        rows.append(f"| {name} | " + " | ".join(cells) + " |")
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="manoeuvring run length, s")
    parser.add_argument("--spin-s", type=float, default=10.0, help="spinning run length, s")
    args = parser.parse_args()
    print(f"## The integration alone, Manoeuvring {args.duration:g} s, exact readings\n")
    print("\n".join(kernel_table(args.duration)))
    print(f"\n## The filters, Manoeuvring {args.duration:g} s, exact readings, nearly-exact noise settings\n")
    print("\n".join(filter_table(args.duration)))
    print(f"\n## A perfect sensor spinning on the spot for {args.spin_s:g} s, no aiding, default priors\n")
    print("\n".join(spin_table(args.spin_s)))


if __name__ == "__main__":
    main()
