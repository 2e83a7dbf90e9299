"""Attitude on a handheld IMU with optical truth (BROAD): our filter against Madgwick and gyro integration.

    .venv/bin/python bench/attitude_broad.py [--data ../shared/data/broad] [--only 02,16] [--max-s S]
        [--truth-lag READINGS] [--segments S]

For each trial of ``--data`` (``<trial>.npz``, BROAD's arrays; what they hold and where they come
from: that folder's README), prints the tilt RMS and heading RMS (deg) of:

- Madgwick's filter, 6 axes, gain 0.033 (the ``ahrs`` package, 0.4.0: the independent peer issue 24
  names), from the first reading (it levels itself at rest);
- plain gyro integration, the rest window's mean gyro reading removed as the bias, started from the
  rest window's levelled attitude, each interval turned by its end reading; and the same with the
  mean of the interval's two readings (our filter's rule: :func:`gyro_integration`);
- our filter unaided (``gravity_continuous_mode: never``), with its default self-aiding (the
  defaults, so ``auto``: continuous gravity on), and with ZUPT and ZARU on as well (their detector
  sized from the noise and their gate at its defaults: the configuration issue 24 found 2-12 times
  worse than unaided), each with the reading noises measured from the
  trial's rest window (the std per axis, averaged over the axes), static levelling over that window,
  the site's latitude and longitude; nothing else set per trial;

and for ours the median reported tilt and heading sigma (deg) and the share of epochs with the
error inside 3 sigma (tilt: the two horizontal rotation errors' covariance, ENU axes,
``sigma = sqrt(P_E + P_N)``; heading: ``sqrt(P_U)``).

The reader is here, not in ``sins_ukf_core``: nothing else reads BROAD, and the package's data are
ROS bags; this is the bench's own data. Scoring (BROAD's metric, as the data README gives it):
``e = q_est q_true^-1`` (earth frame), tilt ``2 acos sqrt(e_w^2 + e_z^2)``, heading
``2 atan |e_z / e_w|``, each estimate first turned about the vertical by its heading offset at the
first scored epoch (the earth frames differ by a heading); scored from the end of the first 10 s
(at rest) to 5 s after the last moving reading, every 5th reading (57 Hz), where the optical
reference is present. The gyro lags the optical reference by about 1.2 readings; not corrected
(``--truth-lag 1.2`` scores against the reference delayed by it instead: the lag does not cost every
estimator alike, see :func:`gyro_integration`).

``--segments S`` adds, per trial, where the heading error grows: each estimator's heading RMS and
mean signed error (deg) over each ``S`` s of the scored epochs, and the gyro bias our default
filter ends with against the mean gyro reading of the trial's final rest (both less the first rest's
mean, body axes, mdeg/s): what the readings say the bias did, against what the filter learned.

On stderr, for each of our runs: its CPU per reading (the whole run, scoring included, through
``Estimator.step`` one reading at a time, as a node steps it) and its self-aiding counters.

About 1-2 min for both trials on this 2-core machine (as its load goes).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from sins_ukf_core import quaternion as quat
from sins_ukf_core.config import EstimatorConfig
from sins_ukf_core.constants import DEG
from sins_ukf_core.estimator import Estimator

REST_S = 10.0
"""Each trial starts with at least this much at rest (the data README): the rest window, s."""
AFTER_MOVEMENT_S = 5.0
SCORE_EVERY = 5
SITE = {"initial_latitude_deg": 52.51, "initial_longitude_deg": 13.32, "initial_height_m": 50.0}
"""TU Berlin, where BROAD was recorded (the height is not given: it changes gravity by 0.2 mm/s^2)."""
MADGWICK_GAIN = 0.033


def load(path: Path) -> dict[str, np.ndarray]:
    """One trial's arrays: ``acc`` (N, 3) m/s^2, ``gyr`` (N, 3) rad/s (IMU axes), ``truth`` (N, 4)
    body to the reference's ENU-like frame (NaN where lost), ``movement`` (N,), ``fs`` Hz."""
    with np.load(path) as d:
        return {"acc": d["imu_acc"], "gyr": d["imu_gyr"], "truth": d["opt_quat"], "movement": d["movement"],
                "fs": float(d["fs"])}


def delayed(truth: np.ndarray, lag: float) -> np.ndarray:
    """The reference ``(N, 4)`` as it was ``lag`` readings earlier (at reading ``k``, ``k - lag``: the
    two readings around it normalised-lerped; NaN where either is missing or before the start), to
    score against the reference the gyro lags (about 1.2 readings, the data README) and see what
    the lag costs each estimator."""
    whole = int(np.floor(lag))
    fraction = lag - whole
    out = np.full_like(truth, np.nan)
    a, b = truth[1:len(truth) - whole], truth[:len(truth) - whole - 1]
    b = np.where((np.einsum("ij,ij->i", a, b) < 0.0)[:, None], -b, b)
    mix = (1.0 - fraction) * a + fraction * b
    out[whole + 1:] = mix / np.linalg.norm(mix, axis=1, keepdims=True)
    return out


def scored_epochs(trial: dict[str, np.ndarray]) -> np.ndarray:
    fs = trial["fs"]
    moving = np.flatnonzero(trial["movement"])
    end = len(trial["acc"]) - 1
    if moving.size:
        end = min(end, int(moving[-1] + AFTER_MOVEMENT_S * fs))
    k = np.arange(int(REST_S * fs), end + 1, SCORE_EVERY)
    return k[np.isfinite(trial["truth"][k]).all(axis=1)]


def errors_deg(q_est: np.ndarray, q_true: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tilt and heading errors (deg) of estimates ``(K, 4)`` (body to ENU) against the truth, after the
    heading offset of the first epoch is removed; the heading's signed (about the vertical, BROAD's
    ``2 atan |e_z / e_w|`` its magnitude)."""
    e = quat.multiply(q_est, quat.conjugate(q_true))
    offset = 2.0 * np.arctan2(e[0, 3], e[0, 0])
    turn = quat.from_rpy(0.0, 0.0, -offset)
    e = quat.canonical(quat.multiply(turn, e))
    tilt = 2.0 * np.arccos(np.clip(np.hypot(e[:, 0], e[:, 3]), 0.0, 1.0))
    heading = 2.0 * np.arctan(e[:, 3] / e[:, 0])
    return tilt / DEG, heading / DEG


def rest_noise(trial: dict[str, np.ndarray]) -> tuple[float, float]:
    """The reading noise std (accelerometer m/s^2, gyro rad/s) of the rest window, averaged over axes."""
    n = int(REST_S * trial["fs"])
    return (float(np.sqrt(trial["acc"][:n].var(axis=0).mean())),
            float(np.sqrt(trial["gyr"][:n].var(axis=0).mean())))


def madgwick(trial: dict[str, np.ndarray]) -> np.ndarray:
    from ahrs.filters import Madgwick  # the peer: a dev requirement, not the package's
    # ahrs's Q is the sensor's orientation in the earth frame, scalar first: body to ENU-like earth.
    return Madgwick(gyr=trial["gyr"], acc=trial["acc"], frequency=trial["fs"], gain=MADGWICK_GAIN).Q


def levelled(accel_b: np.ndarray) -> np.ndarray:
    """``q_nb`` of roll and pitch from a mean specific force (body axes), yaw 0, as static levelling."""
    roll = np.arctan2(accel_b[1], accel_b[2])
    pitch = np.arctan2(-accel_b[0], np.hypot(accel_b[1], accel_b[2]))
    return quat.from_rpy(roll, pitch, 0.0)


def gyro_integration(trial: dict[str, np.ndarray], rule: str = "end") -> np.ndarray:
    """Attitude at every reading (NaN before the rest window's end) from the rest-levelled start.

    ``rule`` end: each interval turned by the reading at its end (``q_k = q_(k-1) exp(w_k dt)``, the
    plain integration issue 24 names); trapezoid: by the mean of the two readings that bound it, our
    filter's rule for sampled readings (``integrator: second_order``, less its coning term): half a
    reading (1.75 ms at 285.7 Hz) later than end, and the gyro already lags the optical reference by
    about 1.2 readings, so end scores better on fast turns (module docstring; docs/results.md)."""
    n, dt = int(REST_S * trial["fs"]), 1.0 / trial["fs"]
    rate = trial["gyr"] - trial["gyr"][:n].mean(axis=0)
    turns = quat.exp((rate[n:-1] if rule == "end" else 0.5 * (rate[n - 1:-2] + rate[n:-1])) * dt)
    q = np.full((len(trial["gyr"]), 4), np.nan)
    q[n - 1] = levelled(trial["acc"][:n].mean(axis=0))
    for k, turn in enumerate(turns, start=n):
        q[k] = quat.multiply(q[k - 1], turn)
    return q


def ours(trial: dict[str, np.ndarray], epochs: np.ndarray, **overrides) -> dict[str, np.ndarray]:
    """Our filter's ``q_nb``, tilt and heading sigma (rad) at ``epochs``, and its self-aiding counters."""
    accel_std, gyro_std = rest_noise(trial)
    n = int(REST_S * trial["fs"])
    noises = {"accel_noise_std_m_s2": accel_std, "gyro_noise_std_rad_s": gyro_std}
    config = EstimatorConfig(init_mode="static_levelling", levelling_samples=n, **noises, **SITE, **overrides)
    est = Estimator(config)
    wanted = np.zeros(len(trial["acc"]), bool)
    wanted[epochs] = True
    q, tilt_sigma, heading_sigma, b_g = [], [], [], []
    dt = 1.0 / trial["fs"]
    for k, (a, w) in enumerate(zip(trial["acc"], trial["gyr"], strict=True)):
        est.step(k * dt, a, w)
        if wanted[k]:
            sol = est.solution()
            theta = sol.cov_pose_n[3:, 3:]
            q.append(sol.q_nb)
            tilt_sigma.append(np.sqrt(theta[0, 0] + theta[1, 1]))
            heading_sigma.append(np.sqrt(theta[2, 2]))
            b_g.append(sol.sensor_errors[-3:])  # the gyro biases close the sensor errors (rad/s)
    return {"q": np.array(q), "tilt_sigma": np.array(tilt_sigma), "heading_sigma": np.array(heading_sigma),
            "b_g": np.array(b_g),
            "counts": {sensor: dict(counts) for sensor, counts in est.aiding_counters.items()
                       if sensor in ("gravity_continuous", "zero_velocity", "zero_angular_rate")}}


def trial_rows(name: str, trial: dict[str, np.ndarray]) -> tuple[list[str], dict[str, np.ndarray],
                                                                 np.ndarray]:
    """The trial's table rows, each estimator's signed heading error (deg) at the scored epochs, and the
    default filter's gyro biases there ``(K, 3)`` rad/s."""
    epochs = scored_epochs(trial)
    truth = trial["truth"][epochs]
    rows, headings, b_g = [], {}, np.empty((0, 3))
    for label, q in (("Madgwick 6-axis, gain 0.033", madgwick(trial)[epochs]),
                     ("gyro integration, rest bias", gyro_integration(trial)[epochs]),
                     ("gyro integration, trapezoid", gyro_integration(trial, "trapezoid")[epochs])):
        tilt, headings[label] = errors_deg(q, truth)
        rows.append(f"| {name} | {label} | {_rms(tilt):.2f} | {_rms(headings[label]):.2f} | | | | |")
    for label, overrides in (("ours, unaided", {"gravity_continuous_mode": "never"}),
                             ("ours, default self-aiding", {}),
                             ("ours, + ZUPT and ZARU", {"zupt_enabled": True, "zaru_enabled": True})):
        cpu_s = time.process_time()
        run = ours(trial, epochs, **overrides)
        per_reading_us = 1e6 * (time.process_time() - cpu_s) / len(trial["acc"])
        tilt, headings[label] = errors_deg(run["q"], truth)
        ts, hs = run["tilt_sigma"] / DEG, run["heading_sigma"] / DEG
        rows.append(f"| {name} | {label} | {_rms(tilt):.2f} | {_rms(headings[label]):.2f} | "
                    f"{np.median(ts):.2f} | {np.median(hs):.2f} | {100 * np.mean(tilt <= 3 * ts):.1f} | "
                    f"{100 * np.mean(np.abs(headings[label]) <= 3 * hs):.1f} |")
        print(f"{name} {label}: {per_reading_us:.0f} us of CPU a reading; {run['counts'] or ''}",
              file=sys.stderr)
        if not overrides:
            b_g = run["b_g"]
    return rows, headings, b_g


def segment_rows(name: str, trial: dict[str, np.ndarray], headings: dict[str, np.ndarray], b_g: np.ndarray,
                 segment_s: float) -> list[str]:
    """``--segments``: the heading RMS / mean signed error (deg) of each estimator over each
    ``segment_s`` of the scored epochs, then the gyro's final rest (its last ``REST_S``, where BROAD
    marks no movement) and the default filter's last gyro-bias estimate, each less the first rest's mean
    gyro reading, body axes, mdeg/s."""
    t = scored_epochs(trial) / trial["fs"]
    rows = ["| trial | from, s | " + " | ".join(headings) + " |", "|---|---|" + "---|" * len(headings)]
    for start in np.arange(t[0], t[-1], segment_s):
        inside = (t >= start) & (t < start + segment_s)
        if not inside.any():  # a gap in the scored epochs longer than a segment: no row, no NaN
            continue
        rows.append(f"| {name} | {start:.0f} | " + " | ".join(
            f"{_rms(h[inside]):.2f} / {np.mean(h[inside]):+.2f}" for h in headings.values()) + " |")
    n = int(REST_S * trial["fs"])
    first_rest = trial["gyr"][:n].mean(axis=0)
    final = trial["gyr"][-n:]
    still = not trial["movement"][-n:].any()
    mdeg = 1e3 / DEG
    rows.append(f"\n{name}: gyro bias less the first rest's mean, mdeg/s (x, y, z): final rest's mean "
                f"{np.array2string((final.mean(axis=0) - first_rest) * mdeg, precision=1)}"
                f"{'' if still else ' (movement in it)'}; ours (default) at the last scored epoch "
                f"{np.array2string((b_g[-1] - first_rest) * mdeg, precision=1)}")
    return rows


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    shared = Path(__file__).resolve().parents[1] / ".." / "shared"
    parser.add_argument("--data", type=Path, default=shared / "data" / "broad")
    parser.add_argument("--only", default="", help="comma-separated trial number prefixes (02,16)")
    parser.add_argument("--truth-lag", type=float, default=0.0,
                        help="score against the optical reference delayed by this many readings (the gyro's "
                             "lag, about 1.2; 0: BROAD's metric as it is)")
    parser.add_argument("--segments", type=float, default=0.0,
                        help="also each estimator's heading error by segments of this many seconds, and the "
                             "default filter's final gyro bias against the final rest's readings (0: not)")
    parser.add_argument("--max-s", type=float, default=None,
                        help="only the first this many seconds of each trial (a quick check), s")
    args = parser.parse_args(argv)
    segments = []
    paths = sorted(args.data.glob("*.npz"))
    if args.only:
        paths = [p for p in paths if p.name.split("_")[0] in args.only.split(",")]
    if not paths:
        print(f"no BROAD trials in {args.data}", file=sys.stderr)
        return 1
    print("| trial | estimator | tilt RMS, deg | heading RMS, deg | median tilt sigma, deg | "
          "median heading sigma, deg | tilt in 3 sigma, % | heading in 3 sigma, % |")
    print("|---|---|---|---|---|---|---|---|")
    for path in paths:
        trial = load(path)
        if args.max_s is not None:
            keep = int(args.max_s * trial["fs"])
            trial = {key: value[:keep] if np.ndim(value) else value for key, value in trial.items()}
        if args.truth_lag:
            trial["truth"] = delayed(trial["truth"], args.truth_lag)
        name = path.stem.split("_")[0]
        rows, headings, b_g = trial_rows(name, trial)
        print("\n".join(rows), flush=True)
        if args.segments:
            segments.append((name, trial, headings, b_g))
    for name, trial, headings, b_g in segments:
        print(f"\nheading RMS / mean signed error by {args.segments:g} s, deg\n")
        print("\n".join(segment_rows(name, trial, headings, b_g, args.segments)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
