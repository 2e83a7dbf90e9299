"""Every formulation, unaided, over short windows of the real recordings in ``../shared/data``, each
window started from the reference state: the end error and whether the truth is inside 3 sigma.

    .venv/bin/python bench/formulations_real_data.py [--windows 20] [--recordings comma pyshoe jackal]
                                                     [--config-random-walks]

Unaided, an INS drifts without bound: short windows from the reference test the mechanization and
its covariance. Every window runs through every configuration in turn (interleaved: machine load
hits all alike), one set of noise and priors per recording: ``input 15``/``21`` (readings drive the
mechanization, error-state filter); ``meas 16``, ``meas 28`` (IMU as measurement; 28 with consider
sensor errors, the default), ``meas 28 paper`` (``sensor_errors_from_imu: true``), all second
order; the measurement ones again with ``integrator: study``. The filter runs in the IMU's axes.

- ``comma2k19_ex1`` (phone IMU ~104 Hz, forward-right-down, car): comma's INS pose in ECEF at
  20 Hz, mapped to the IMU by ``q_e_imu = q_e_base o q_base_imu`` (META's mounting; camera = IMU
  point), interpolated to the IMU stamps (cubic Hermite position with the reference velocity,
  linear velocity, slerp). Even starts; ends at 1, 2, 5 s: horizontal, 3D and attitude error.
- ``pyshoe/<trial>`` (foot IMU 200 Hz; VICON marker position per sample, frame ``vicon`` z up,
  taken as ENU at UTIAS): a window starts at a stance (slowest sample of a run below 0.15 m/s)
  ending a real stride (0.4-2.0 s, >= 0.5 m) and ends at the next stance and the one after (1, 2
  strides): the foot is flat again there, so the unknown marker-to-IMU lever arm mostly cancels,
  which it does not mid-swing. Initial attitude from the stride before, not levelling (stances of
  0.1-0.4 s with the foot still turning at 0.3-0.5 rad/s: levelling differs from it by 1.3-3.8 deg
  median, two stride alignments of one instant by 0.2-1.3 deg): the gyro carries the specific
  force over that stride into the axes of its start, where the VICON velocity change (~0) and
  displacement fix the attitude by TRIAD; the gyro carries it on. Initial velocity VICON's.
  Windows touching a VICON dropout or jump are skipped. Position error only.
- ``robot_localization_test2.bag`` (Jackal, 50 Hz, IMU axes = base_link): no position truth (its
  wheel odometry ends at (-9.1, 21.7) m, robot_localization's fused output at (1.04, 3.49) m); the
  IMU's own orientation, whose rate matches its gyro best at lag 0 (0.012-0.025 rad/s RMS, gyro
  noise 0.008-0.011), is the attitude reference. Initial velocity: the odometry's, turned by it;
  latitude: the config's. Ends at 1, 2, 5 s.

Noise, measured per recording and axis (printed): one reading's white noise from the second
difference (``6 sigma^2``; median absolute deviation, so bursts of motion are not noise), given to
every step as its covariance; the specific-force and rate random walks from the first difference
less that noise (``q^2 dt``, largest axis), or the config's (``--config-random-walks``). Priors in
``PRIORS``. "In 3σ": squared Mahalanobis distance of the end error at most 9 (consistent: 97 % of
3-D errors), in brackets the median NEES per dimension (consistent: 0.79). Step: median
``Estimator.step`` time over the recording. Ratios: paired with ``input 15``, same window and end.
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from collections import Counter, defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sins_ukf_core import earth
from sins_ukf_core import quaternion as quat
from sins_ukf_core.config import EstimatorConfig
from sins_ukf_core.constants import DEG
from sins_ukf_core.estimator import Estimator

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"  # ../shared/data from the repository

_SECOND, _STUDY = dict(integrator="second_order"), dict(integrator="study")
_MEAS_28, _PAPER = (dict(filter_states=28, sensor_errors_from_imu=from_imu) for from_imu in (False, True))
CONFIGS = {label: dict(attitude="multiplicative", **kw) for label, kw in {
    "input 15": dict(imu_role="input", filter_states=15, **_SECOND),
    "input 21": dict(imu_role="input", filter_states=21, **_SECOND),
    "meas 16": dict(imu_role="measurement", filter_states=16, **_SECOND),
    "meas 28": dict(imu_role="measurement", **_MEAS_28, **_SECOND),
    "meas 28 paper": dict(imu_role="measurement", **_PAPER, **_SECOND),
    "meas 16 study": dict(imu_role="measurement", filter_states=16, **_STUDY),
    "meas 28 study": dict(imu_role="measurement", **_MEAS_28, **_STUDY),
    "meas 28 paper study": dict(imu_role="measurement", **_PAPER, **_STUDY),
}.items()}
"""Every configuration scored (explicit, so a changed default cannot change the benchmark)."""

PRIORS = {
    # The reference's relative accuracy over seconds (not stated by comma: 0.1 m, 0.05 m/s); the
    # IMU sits 0.5-0.7 deg off the camera axes (META's Wahba check, not applied); accel minus
    # reference up to 0.14 m/s^2, z scale 1.5 % low; gyro bias-corrected by the phone (5e-4 rad/s).
    "comma": dict(initial_position_std_m=0.1, initial_velocity_std_m_s=0.05,
                  initial_attitude_std_deg=[0.75, 0.75, 0.5], initial_accel_bias_std_m_s2=0.15,
                  initial_gyro_bias_std_rad_s=0.002, initial_scale_factor_std=0.02),
    # VICON to the mm, the marker not the IMU; stride alignment as good as two of them agree
    # (tilt 0.2-1.3 deg, yaw 0.6-1.4 deg median differences); an industrial MEMS's biases and scale.
    "pyshoe": dict(initial_position_std_m=0.01, initial_velocity_std_m_s=0.02,
                   initial_attitude_std_deg=[0.75, 0.75, 2.0], initial_accel_bias_std_m_s2=0.05,
                   initial_gyro_bias_std_rad_s=0.0035, initial_scale_factor_std=0.005),
    # The IMU's own stated orientation std (2.6e-7, 2.6e-7, 2.5e-5 rad^2); skid-steer odometry's
    # speed; a consumer MEMS's biases.
    "jackal": dict(initial_position_std_m=0.1, initial_velocity_std_m_s=0.1,
                   initial_attitude_std_deg=[0.03, 0.03, 0.29], initial_accel_bias_std_m_s2=0.1,
                   initial_gyro_bias_std_rad_s=0.005, initial_scale_factor_std=0.01),
}
UTIAS_LLA = (43.78 * DEG, -79.47 * DEG, 190.0)
"""Where the VICON room is, roughly (rad, rad, m): for gravity and the Earth's rate only."""
STANCE_SPEED_M_S = 0.15
STANCE_GAP_S = 0.2
VICON_JUMP_M_S = 10.0
CHI2_3SIGMA = 9.0
SCORES = ("horizontal", "position", "attitude", "position_d2", "attitude_d2")


@dataclass(frozen=True)
class Snapshot:
    """The reference at reading ``index`` of a window (ECEF m, quaternion body->ECEF; None where
    the recording has no such truth); ``label`` says how far into the window (``5 s``, ``1 stride``)."""

    label: str
    index: int
    r_e: np.ndarray | None
    q_eb: np.ndarray | None


@dataclass(frozen=True)
class Window:
    """Readings from the start (index 0) to the last snapshot and the reference state at the start."""

    t: np.ndarray
    accel: np.ndarray
    gyro: np.ndarray
    r_e: np.ndarray
    v_e: np.ndarray
    q_eb: np.ndarray
    snapshots: tuple[Snapshot, ...]


@dataclass(frozen=True)
class Recording:
    name: str
    settings: dict
    noise_std: np.ndarray  # (6,) per-axis std of one reading [accel m/s^2, gyro rad/s]
    windows: list[Window]


# --- reading the recordings ----------------------------------------------------------------
def read_topic(bag: Path, topic: str) -> dict[str, np.ndarray]:
    """A topic's ``sensor_msgs/Imu`` (t, accel, gyro, q) or ``nav_msgs/Odometry`` (t, p, v, q) as
    arrays in header-stamp order (s); quaternions scalar first."""
    store = get_typestore(Stores.ROS1_NOETIC if bag.suffix == ".bag" else Stores.ROS2_JAZZY)
    rows = []
    with AnyReader([bag], default_typestore=store) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        if not connections:
            raise SystemExit(f"{bag}: no topic {topic}")
        imu = connections[0].msgtype == "sensor_msgs/msg/Imu"
        for connection, _, raw in reader.messages(connections=connections):
            msg = reader.deserialize(raw, connection.msgtype)
            if imu:
                vectors, o = (msg.linear_acceleration, msg.angular_velocity), msg.orientation
            else:
                vectors, o = (msg.pose.pose.position, msg.twist.twist.linear), msg.pose.pose.orientation
            a, b = ((v.x, v.y, v.z) for v in vectors)
            rows.append((msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec, *a, *b, o.w, o.x, o.y, o.z))
    a = np.array(rows)
    a = a[np.argsort(a[:, 0], kind="stable")]
    names = ("accel", "gyro") if imu else ("p", "v")
    return {"t": a[:, 0], names[0]: a[:, 1:4], names[1]: a[:, 4:7], "q": a[:, 7:11]}


def measured_noise(t: np.ndarray, accel: np.ndarray, gyro: np.ndarray) -> tuple[np.ndarray, tuple]:
    """Per-axis std of one reading ``(6,)`` and the random walks ``(m/s^2/sqrt(s), rad/s/sqrt(s))``
    of specific force and rate, largest axis (the module docstring says how)."""
    y = np.hstack((accel, gyro))
    d2 = y[2:] - 2.0 * y[1:-1] + y[:-2]
    sigma = 1.4826 * np.median(np.abs(d2 - np.median(d2, axis=0)), axis=0) / np.sqrt(6.0)
    dt = float(np.median(np.diff(t)))
    walk = np.sqrt(np.maximum((np.diff(y, axis=0) ** 2).mean(axis=0) - 2.0 * sigma**2, 0.0) / dt)
    return sigma, (float(walk[:3].max()), float(walk[3:].max()))


def recording(name: str, prior: str, imu: dict, windows: list[Window], measured_walks: bool,
              lla: tuple | None) -> Recording:
    """The EstimatorConfig fields every configuration of a recording shares: the priors, the largest
    axis's reading noise (the initial ``f_b``, ``w_ib_b`` stds; each step gets every axis's own), the
    measured random walks unless not ``measured_walks``, the start point ``lla`` (rad, rad, m)."""
    sigma, walks = measured_noise(imu["t"], imu["accel"], imu["gyro"])
    settings = dict(PRIORS[prior], accel_noise_std_m_s2=float(sigma[:3].max()),
                    gyro_noise_std_rad_s=float(sigma[3:].max()))
    if measured_walks:
        settings.update(specific_force_random_walk_m_s2_per_sqrt_s=walks[0],
                        angular_rate_random_walk_rad_s_per_sqrt_s=walks[1])
    if lla is not None:
        settings.update(initial_latitude_deg=float(lla[0]) / DEG, initial_longitude_deg=float(lla[1]) / DEG,
                        initial_height_m=float(lla[2]))
    return Recording(name, settings, sigma, windows)


def reference_at(ref: dict[str, np.ndarray], t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(r_e, v_e, q_eb)`` of a 20 Hz reference at ``t`` (s): cubic Hermite position with the
    reference's velocity (a car's acceleration is smooth over 50 ms), linear velocity, slerp."""
    k = int(np.clip(np.searchsorted(ref["t"], t) - 1, 0, len(ref["t"]) - 2))
    h = ref["t"][k + 1] - ref["t"][k]
    s = (t - ref["t"][k]) / h
    r0, r1, v0, v1 = ref["r_e"][k], ref["r_e"][k + 1], ref["v_e"][k], ref["v_e"][k + 1]
    r = ((2 * s**3 - 3 * s**2 + 1) * r0 + (s**3 - 2 * s**2 + s) * h * v0
         + (3 * s**2 - 2 * s**3) * r1 + (s**3 - s**2) * h * v1)
    q0, q1 = ref["q_eb"][k], ref["q_eb"][k + 1]
    # Slerp; log takes the shorter way whatever the sign of q1.
    q = quat.multiply(q0, quat.exp(s * quat.log(quat.multiply(quat.conjugate(q0), q1))))
    return r, (1 - s) * v0 + s * v1, q


def evenly(available: int, count: int) -> np.ndarray:
    """At most ``count`` of ``available`` indices, spread evenly."""
    return np.unique(np.linspace(0, available - 1, count).astype(int)) if available else np.array([], int)


def after(t: np.ndarray, i0: int, length_s: float) -> int:
    return int(np.argmin(np.abs(t - (t[i0] + length_s))))  # the reading nearest length_s after i0


def window_of(imu: dict, i0: int, snapshots: list[Snapshot], r_e, v_e, q_eb) -> Window:
    """The readings from ``i0`` to the last snapshot, snapshot indices relative to ``i0``."""
    stop = max(s.index for s in snapshots) + 1
    relative = tuple(Snapshot(s.label, s.index - i0, s.r_e, s.q_eb) for s in snapshots)
    return Window(imu["t"][i0:stop], imu["accel"][i0:stop], imu["gyro"][i0:stop], r_e, v_e,
                  quat.normalize(q_eb), relative)


def comma(count: int, measured_walks: bool) -> list[Recording]:
    """comma2k19_ex1: windows started evenly, ends at 1, 2, 5 s (the module docstring)."""
    folder = DATA / "comma2k19_ex1"
    meta = yaml.safe_load((folder / "META.yaml").read_text(encoding="utf-8"))
    imu, odom = read_topic(folder, "/imu/data"), read_topic(folder, "/ground_truth/odometry")
    q_base_imu = quat.from_dcm(np.array(meta["frames"]["imu_to_base_link"]["matrix"]))
    # twist.linear is in base_link axes; the orientation maps base_link to ECEF.
    ref = {"t": odom["t"], "r_e": odom["p"], "v_e": quat.rotate(odom["q"], odom["v"]),
           "q_eb": quat.multiply(odom["q"], q_base_imu)}
    windows = []
    for i0 in np.searchsorted(imu["t"], np.linspace(ref["t"][0] + 0.5, ref["t"][-1] - 5.1, count)):
        snaps = [Snapshot(f"{length:g} s", j, *reference_at(ref, imu["t"][j])[::2])
                 for length in (1.0, 2.0, 5.0) for j in [after(imu["t"], i0, length)]]
        windows.append(window_of(imu, i0, snaps, *reference_at(ref, imu["t"][i0])))
    return [recording("comma2k19_ex1", "comma", imu, windows, measured_walks,
                      earth.ecef_to_geodetic(ref["r_e"][0]))]


def triad(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Orthonormal columns ``[a, a x b, a x (a x b)]`` (normalised): the frame two vectors fix."""
    e1 = a / np.linalg.norm(a)
    e2 = np.cross(a, b)
    e2 /= np.linalg.norm(e2)
    return np.column_stack((e1, e2, np.cross(e1, e2)))


def stride_attitude(t, accel, gyro, i0: int, i1: int, v_n, p_n, g: float) -> np.ndarray:
    """``C_nb`` at ``i1`` from the stride ``i0..i1`` (ENU = vicon axes; the module docstring).

    Over one stride the Earth's rate (15 deg/h) and Coriolis are far below the errors, so the
    frame is taken as inertial: ``C_nb0 u = dv + g_up T`` and ``C_nb0 U = dp - v0 T + g_up T^2/2``,
    ``u``, ``U`` the single and double integrals of the specific force in the axes of ``b0``.
    """
    q = np.array([1.0, 0.0, 0.0, 0.0])
    qs = [q]
    for k in range(i0, i1):
        # Midpoint rate: second order, plenty for one second of attitude.
        q = quat.multiply(q, quat.exp(0.5 * (gyro[k] + gyro[k + 1]) * (t[k + 1] - t[k])))
        qs.append(q)
    f_b0 = quat.rotate(np.array(qs), accel[i0:i1 + 1])
    dt = np.diff(t[i0:i1 + 1])[:, None]
    vel = np.vstack((np.zeros(3), np.cumsum(0.5 * (f_b0[1:] + f_b0[:-1]) * dt, axis=0)))
    u, big_u = vel[-1], (0.5 * (vel[1:] + vel[:-1]) * dt).sum(axis=0)
    span, up = t[i1] - t[i0], np.array([0.0, 0.0, g])
    nav = triad(v_n[i1] - v_n[i0] + up * span, p_n[i1] - p_n[i0] - v_n[i0] * span + up * span**2 / 2)
    return nav @ triad(u, big_u).T @ quat.to_dcm(q)


def stances(t: np.ndarray, v_n: np.ndarray) -> np.ndarray:
    """Index of the slowest sample of each stance: a run of samples slower than ``STANCE_SPEED_M_S``
    (5-sample mean of the speed), runs less than ``STANCE_GAP_S`` apart merged (the speed of a
    foot at rest flickers about any threshold; a swing lasts 0.3 s and more)."""
    speed = np.convolve(np.linalg.norm(v_n, axis=1), np.ones(5) / 5, mode="same")
    edges = np.diff(np.r_[0, (speed < STANCE_SPEED_M_S).astype(int), 0])
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    new = np.r_[True, t[starts[1:]] - t[stops[:-1] - 1] > STANCE_GAP_S]
    return np.array([a + int(np.argmin(speed[a:b]))
                     for a, b in zip(starts[new], stops[np.r_[new[1:], True]], strict=True)])


def stride_windows(t: np.ndarray, p_n: np.ndarray, v_n: np.ndarray) -> list[tuple[int, ...]]:
    """``(i0, i1, i2[, i3])``: a real stride ``i0..i1`` to align on, then one or two to score.

    A real stride lasts 0.4-2.0 s and moves at least 0.5 m; no VICON glitch (a held position, an
    occluded marker: up to 62 samples in one trial; or a jump faster than ``VICON_JUMP_M_S``, a
    foot stays below ~6) from ``i0`` to the window's end, with a margin for the velocity's gradient.
    """
    step = np.diff(p_n, axis=0)
    glitch = np.all(step == 0.0, axis=1) | (np.linalg.norm(step, axis=1) > VICON_JUMP_M_S * np.diff(t))
    glitches = np.r_[0, np.cumsum(glitch)]

    def real(a: int, b: int) -> bool:
        clean = glitches[min(b + 2, len(t) - 1)] == glitches[max(a - 2, 0)]
        return clean and 0.4 <= t[b] - t[a] <= 2.0 and np.hypot(*(p_n[b, :2] - p_n[a, :2])) >= 0.5

    marks = list(stances(t, v_n))
    out = []
    for k in range(len(marks) - 2):
        chain = marks[k:k + 4]
        good = list(itertools.takewhile(lambda pair: real(*pair), itertools.pairwise(chain)))
        if len(good) >= 2:
            out.append(tuple(chain[:len(good) + 1]))
    return out


def pyshoe(count: int, measured_walks: bool) -> list[Recording]:
    """Every pyshoe trial: a window per stride start, ends 1 and 2 strides later (the module docstring)."""
    origin = earth.geodetic_to_ecef(*UTIAS_LLA)
    c_en = earth.dcm_ecef_from_enu(UTIAS_LLA[0], UTIAS_LLA[1])
    q_en = quat.from_dcm(c_en)
    g = float(earth.normal_gravity_magnitude(UTIAS_LLA[0], UTIAS_LLA[2]))
    out = []
    for trial in sorted(p for p in (DATA / "pyshoe").iterdir() if p.is_dir()):
        imu, vicon = read_topic(trial, "/imu/data"), read_topic(trial, "/ground_truth/odometry")
        if not np.array_equal(imu["t"], vicon["t"]):
            raise SystemExit(f"{trial}: VICON and IMU stamps differ (META.yaml: one truth per IMU sample)")
        t, p_n = imu["t"], vicon["p"]
        v_n = np.gradient(p_n, t, axis=0)
        chains = stride_windows(t, p_n, v_n)
        windows = []
        for i0, i1, *ends in [chains[k] for k in evenly(len(chains), count)]:
            q_nb = quat.from_dcm(stride_attitude(t, imu["accel"], imu["gyro"], i0, i1, v_n, p_n, g))
            snaps = [Snapshot(f"{n} stride{'s' * (n > 1)}", j, origin + c_en @ p_n[j], None)
                     for n, j in enumerate(ends, start=1)]
            windows.append(window_of(imu, i1, snaps, origin + c_en @ p_n[i1], c_en @ v_n[i1],
                                     quat.multiply(q_en, q_nb)))
        out.append(recording(f"pyshoe/{trial.name}", "pyshoe", imu, windows, measured_walks, UTIAS_LLA))
    return out


def jackal(count: int, measured_walks: bool) -> list[Recording]:
    """The Jackal bag: attitude against the IMU's own orientation, ends at 1, 2, 5 s."""
    bag = DATA / "robot_localization_test2.bag"
    imu, odom = read_topic(bag, "/imu/data"), read_topic(bag, "/jackal_velocity_controller/odom")
    c = EstimatorConfig()
    lla = (c.initial_latitude_deg * DEG, c.initial_longitude_deg * DEG, c.initial_height_m)
    origin = earth.geodetic_to_ecef(*lla)
    # The IMU's orientation is base_link to a local level frame, taken as ENU (yaw only moves the
    # Earth's rate, 15 deg/h, between axes).
    q_eb = quat.multiply(quat.from_dcm(earth.dcm_ecef_from_enu(lla[0], lla[1])), quat.normalize(imu["q"]))
    windows = []
    for i0 in np.searchsorted(imu["t"], np.linspace(imu["t"][0] + 0.5, imu["t"][-1] - 5.1, count)):
        v_body = np.array([np.interp(imu["t"][i0], odom["t"], odom["v"][:, axis]) for axis in range(3)])
        snaps = [Snapshot(f"{length:g} s", j, None, q_eb[j])
                 for length in (1.0, 2.0, 5.0) for j in [after(imu["t"], i0, length)]]
        windows.append(window_of(imu, i0, snaps, origin, quat.rotate(q_eb[i0], v_body), q_eb[i0]))
    return [recording("robot_localization_test2 (Jackal)", "jackal", imu, windows, measured_walks, lla)]


# --- running and scoring -------------------------------------------------------------------
def mahalanobis2(e: np.ndarray, cov: np.ndarray) -> float:
    try:
        return float(e @ np.linalg.solve(cov, e))
    except np.linalg.LinAlgError:  # a singular covariance claims certainty: outside
        return float("inf")


def score(est: Estimator, snap: Snapshot) -> dict[str, float]:
    """End errors (m, deg) and squared Mahalanobis distances at one snapshot."""
    sol = est.solution()
    out = {}
    if snap.r_e is not None:
        e = sol.r_e - snap.r_e
        lat, lon, _ = earth.ecef_to_geodetic(snap.r_e)
        e_n = e @ earth.dcm_ecef_from_enu(lat, lon)
        out.update(horizontal=float(np.hypot(e_n[0], e_n[1])), position=float(np.linalg.norm(e)),
                   position_d2=mahalanobis2(e, sol.cov_r_e))
    if snap.q_eb is not None:
        # q_true = q_est o exp(dtheta_b) = exp(C_eb dtheta_b) o q_est: the error in ECEF axes.
        d = quat.log(quat.multiply(snap.q_eb, quat.conjugate(sol.q_eb)))
        out.update(attitude=float(np.linalg.norm(d)) / DEG, attitude_d2=mahalanobis2(d, sol.cov_theta_e))
    # A diverged filter scores as infinitely wrong, never as inside its covariance.
    return out if np.isfinite(list(out.values())).all() else {k: float("inf") for k in out}


def run_window(window: Window, config: EstimatorConfig, r: np.ndarray) -> tuple[dict, list, Counter]:
    """Scores per snapshot label, step times (s) and events (counters, covariance repairs)."""
    est = Estimator(config)
    est.initialize(window.t[0], window.r_e, window.v_e, window.q_eb, window.accel[0], window.gyro[0])
    at = {s.index: s for s in window.snapshots}
    scores, times = {}, []
    for k in range(1, len(window.t)):
        t0 = time.perf_counter()
        est.step(window.t[k], window.accel[k], window.gyro[k], r)
        times.append(time.perf_counter() - t0)
        if k in at:
            scores[at[k].label] = score(est, at[k])
    events = Counter(est.counters)
    events["covariance repairs"] = est.covariance_repairs
    return scores, times, +events


def run(rec: Recording, results: dict, times: dict, events: dict) -> None:
    """Every window through every configuration; results keyed (recording, window, snapshot label)."""
    configs = {label: EstimatorConfig(**rec.settings, **kw) for label, kw in CONFIGS.items()}
    r = np.diag(rec.noise_std**2)
    for w, window in enumerate(rec.windows):
        for label, config in configs.items():
            scores, step_times, counted = run_window(window, config, r)
            for snapshot, s in scores.items():
                results[(rec.name, w, snapshot)][label] = s
            times[(rec.name, label)].extend(step_times)
            events[(rec.name, label)].update(counted)


# --- reporting -----------------------------------------------------------------------------
def fmt(values: list[float]) -> str:
    return f"{np.median(values):.3g}" if values else "-"


def inside(d2: list[float]) -> str:
    """Share inside the 3-sigma ellipsoid and, in brackets, the median NEES per dimension (3)."""
    return f"{100 * np.mean(np.array(d2) <= CHI2_3SIGMA):.0f} % ({np.median(d2) / 3:.2g})" if d2 else "-"


def columns(rows: list[dict], label: str) -> dict[str, list[float]]:
    got = [row[label] for row in rows if label in row]
    return {k: [g[k] for g in got if k in g] for k in SCORES} | {"n": [len(got)]}


def table(name: str, results: dict, times: dict, events: dict) -> None:
    print(f"\n### {name}\n")
    print("| end | configuration | n | horizontal m | 3D m | attitude deg | position in 3σ (NEES) "
          "| attitude in 3σ (NEES) | step ms | events |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    snapshots = list(dict.fromkeys(key[2] for key in results if key[0] == name))
    for snapshot in snapshots:
        rows = [by_label for key, by_label in results.items() if key[0] == name and key[2] == snapshot]
        for label in CONFIGS:
            c = columns(rows, label)
            counted = ", ".join(f"{k} {v}" for k, v in sorted(events[(name, label)].items())) or "-"
            print(f"| {snapshot} | {label} | {c['n'][0]} | {fmt(c['horizontal'])} | {fmt(c['position'])} "
                  f"| {fmt(c['attitude'])} | {inside(c['position_d2'])} | {inside(c['attitude_d2'])} "
                  f"| {1e3 * np.median(times[(name, label)]):.3f} | {counted} |")


def summary(results: dict) -> None:
    """Per configuration over every window and end of every recording: the median paired ratio of
    its end error to the first configuration's on the same window and end, the pooled 3-sigma shares."""
    reference = next(iter(CONFIGS))
    print(f"\n### All recordings pooled (ratios: paired with `{reference}`, same window and end)\n")
    print("| configuration | 3D position error ratio | attitude error ratio | position in 3σ (NEES) "
          "| attitude in 3σ (NEES) |")
    print("|---|---|---|---|---|")
    for label in CONFIGS:
        ratios = {k: [row[label][k] / row[reference][k] for row in results.values()
                      if k in row.get(label, {}) and row[reference][k] > 0] for k in ("position", "attitude")}
        c = columns(list(results.values()), label)
        print(f"| {label} | {fmt(ratios['position'])} | {fmt(ratios['attitude'])} "
              f"| {inside(c['position_d2'])} | {inside(c['attitude_d2'])} |")


def describe(rec: Recording) -> None:
    s = rec.settings
    priors = ", ".join(f"{k.removeprefix('initial_')} {v}" for k, v in s.items()
                       if k.startswith("initial_") and "std" in k)
    walks = (f"{s['specific_force_random_walk_m_s2_per_sqrt_s']:.3g} m/s^2/sqrt(s), "
             f"{s['angular_rate_random_walk_rad_s_per_sqrt_s']:.3g} rad/s/sqrt(s)"
             if "angular_rate_random_walk_rad_s_per_sqrt_s" in s else "the config's defaults")
    print(f"- {rec.name}: {len(rec.windows)} windows; one reading's noise std accel "
          f"{np.array2string(rec.noise_std[:3], precision=3)} m/s^2, gyro "
          f"{np.array2string(rec.noise_std[3:], precision=4)} rad/s; random walks {walks}; priors {priors}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--windows", type=int, default=20, help="most windows per recording (default 20)")
    parser.add_argument("--recordings", nargs="+", choices=("comma", "pyshoe", "jackal"),
                        default=["comma", "pyshoe", "jackal"])
    parser.add_argument("--config-random-walks", action="store_true",
                        help="the config's default specific-force and rate random walks, not the measured")
    args = parser.parse_args()
    sources = {"comma": (comma, DATA / "comma2k19_ex1"), "pyshoe": (pyshoe, DATA / "pyshoe"),
               "jackal": (jackal, DATA / "robot_localization_test2.bag")}
    missing = [str(sources[name][1]) for name in args.recordings if not sources[name][1].exists()]
    if missing:
        raise SystemExit(f"formulations_real_data: the real recordings are not there ({', '.join(missing)}); "
                         f"it reads them from ../shared/data beside the repository ({DATA})")
    if args.windows < 1:
        raise SystemExit("formulations_real_data: --windows must be at least 1")
    recordings = [rec for name in args.recordings
                  for rec in sources[name][0](args.windows, not args.config_random_walks)]
    print(f"## Unaided windows from the reference state (`{' '.join(['.venv/bin/python', *sys.argv])}`)\n")
    results, times, events = defaultdict(dict), defaultdict(list), defaultdict(Counter)
    for rec in recordings:
        describe(rec)
        run(rec, results, times, events)
    for rec in recordings:
        table(rec.name, results, times, events)
    summary(results)
    return 0


if __name__ == "__main__":
    sys.exit(main())
