"""The replay node's logic without ROS: a data source (an iterator of :class:`ReplayItem`) and
a pacer that turns data time into wall-clock deadlines.

The source and the publishing loop are separate so another source (a bag) can feed the
same loop: anything yielding :class:`ReplayItem` works.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from sins_ukf_core import earth
from sins_ukf_core import quaternion as quat
from sins_ukf_core.constants import DEG
from sins_ukf_core.sim.imu import ImuData, SimulatedImu
from sins_ukf_core.sim.imu_profile import ImuProfile
from sins_ukf_core.sim.trajectory import trajectory_from_config

from . import conversions as cv

TRAJECTORY_KEYS = {
    # key: ROS parameter type name ("double", "double_array", "pulses")
    "lat_deg": "double", "lon_deg": "double", "h_m": "double", "duration_s": "double",
    "v0_enu_m_s": "double_array", "a_enu_m_s2": "double_array", "rpy0_deg": "double_array",
    "w_eb_b_rad_s": "double_array", "initial_speed_m_s": "double", "initial_heading_deg": "double",
    "accel_pulses_m_s2": "pulses", "turn_rate_pulses_deg_s": "pulses", "flight_path_pulses_deg": "pulses",
    "roll_pulses_deg": "pulses", "pitch_pulses_deg": "pulses", "turn_gravity_m_s2": "double",
}
"""Trajectory keys the replay node accepts as ``trajectory.<key>`` parameters (pulses: a flat
list, 4 numbers per pulse ``start_s, ramp_s, hold_s, amplitude``)."""


@dataclass
class ReplayItem:
    """One IMU message to publish, and optionally its truth.

    ``t_s`` data time (s; pacing uses differences, the stamp is ``start + t_s`` unless
    ``stamp_ns`` is given); ``accel_b`` m/s^2 (specific force, gravity included) and
    ``gyro_b`` rad/s in the IMU frame; covariances 9 row-major values or None (unknown);
    ``frame_id`` None for the node's; ``truth`` the true odometry at that instant (world
    ENU frame at the trajectory's start) or None.
    """

    t_s: float
    accel_b: np.ndarray
    gyro_b: np.ndarray
    accel_covariance: np.ndarray | None = None
    gyro_covariance: np.ndarray | None = None
    frame_id: str | None = None
    truth: cv.OdometryFields | None = None
    stamp_ns: int | None = None


def parse_trajectory(values: Mapping[str, Any]) -> dict[str, Any]:
    """A trajectory config (``trajectory_from_config``) from flat ``trajectory.*`` values:
    ``type`` plus any keys given; pulse lists come flat (4 numbers per pulse)."""
    config: dict[str, Any] = {"type": values.get("type", "uniform_acceleration")}
    for key, value in values.items():
        if key == "type" or value is None:
            continue
        kind = TRAJECTORY_KEYS.get(key)
        if kind is None:
            raise ValueError(f"trajectory.{key}: unknown key (known: type, {', '.join(TRAJECTORY_KEYS)})")
        if kind == "pulses":
            flat = [float(v) for v in value]
            if len(flat) % 4:
                raise ValueError(f"trajectory.{key}: {len(flat)} numbers, expected 4 per pulse "
                                 f"(start_s, ramp_s, hold_s, amplitude)")
            config[key] = [flat[i:i + 4] for i in range(0, len(flat), 4)]
        elif kind == "double_array":
            config[key] = [float(v) for v in value]
        else:
            config[key] = float(value)
    return config


def truth_in_enu(data: ImuData, lat_deg: float, lon_deg: float, h_m: float) -> dict[str, np.ndarray]:
    """The truth of ``data`` in the ENU frame at a geodetic origin (deg, deg, m): ``p_n``,
    ``q_nb`` (scalar first), ``v_b``, ``w_eb_b``, each (N, ...)."""
    lat, lon = lat_deg * DEG, lon_deg * DEG
    r0_e = earth.geodetic_to_ecef(lat, lon, h_m)
    c_en = earth.dcm_ecef_from_enu(lat, lon)
    q_ne = quat.conjugate(quat.from_dcm(c_en))
    truth = data.truth
    q_be = quat.conjugate(truth.q_eb)
    return {
        "p_n": (truth.r_e - r0_e) @ c_en,
        "q_nb": quat.normalize(quat.multiply(q_ne, truth.q_eb)),
        "v_b": quat.rotate(q_be, truth.v_e),
        "w_eb_b": truth.w_eb_b,
    }


@dataclass
class SimulatedSource:
    """Simulated ADIS16354 data as :class:`ReplayItem` s (see :meth:`items`)."""

    data: ImuData
    truth_n: dict[str, np.ndarray]
    accel_covariance: np.ndarray | None
    gyro_covariance: np.ndarray | None
    origin_lla_deg: tuple[float, float, float]

    def __len__(self) -> int:
        return len(self.data.t)

    def items(self, truth_divider: int = 1) -> Iterator[ReplayItem]:
        """Every reading in order; the truth on every ``truth_divider``-th one (0: never)."""
        d, tn = self.data, self.truth_n
        for k in range(len(d.t)):
            truth = None
            if truth_divider and k % truth_divider == 0:
                truth = cv.truth_odometry_fields(tn["p_n"][k], tn["q_nb"][k], tn["v_b"][k], tn["w_eb_b"][k])
            yield ReplayItem(float(d.t[k]), d.accel_b[k], d.gyro_b[k], self.accel_covariance,
                             self.gyro_covariance, None, truth)


def simulated_source(trajectory: Mapping[str, Any], profile: ImuProfile | None = None, mode: str = "real",
                     seed: int = 1, run: int = 0, output_rate_hz: float | None = None,
                     duration_s: float | None = None, with_covariance: bool = True) -> SimulatedSource:
    """Simulate the readings of ``trajectory`` (a ``trajectory_from_config`` mapping).

    ``output_rate_hz`` None: the device path (819.2 Hz); ``duration_s`` None: the trajectory's.
    Covariances are the simulator's per-sample noise std squared (zero, i.e. unknown, in
    ``perfect`` mode). The truth is in the ENU frame at the trajectory's start point.
    """
    traj = trajectory_from_config(trajectory)
    sim = SimulatedImu(profile, mode, seed)
    data = sim.generate(traj, duration_s, output_rate_hz, run=run)
    origin = (float(traj.lat_deg), float(traj.lon_deg), float(traj.h_m))
    accel_cov = gyro_cov = None
    if with_covariance:
        accel_std, gyro_std = data.accel_noise_std_m_s2, data.gyro_noise_std_rad_s
        accel_cov = cv.imu_covariance(accel_std) if accel_std > 0 else None
        gyro_cov = cv.imu_covariance(gyro_std) if gyro_std > 0 else None
    return SimulatedSource(data, truth_in_enu(data, *origin), accel_cov, gyro_cov, origin)


class Pacer:
    """Wall-clock deadlines for data times: ``rate_factor`` 1 real time, 2 twice as fast, 0 as
    fast as possible. Late items go out at once (no skipping, no catching up by bursts
    beyond what is late)."""

    def __init__(self, rate_factor: float, clock: Callable[[], float] = time.perf_counter,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        if not (math.isfinite(rate_factor) and rate_factor >= 0.0):
            raise ValueError(f"rate_factor: {rate_factor!r} must be >= 0")
        self.rate_factor = rate_factor
        self._clock, self._sleep = clock, sleep
        self._t0_data: float | None = None
        self._t0_wall = 0.0
        self.late = 0

    def wait(self, t_data: float) -> None:
        """Sleep until the deadline of ``t_data`` (the first call starts the clock)."""
        if self.rate_factor == 0.0:
            return
        if self._t0_data is None:
            self._t0_data, self._t0_wall = t_data, self._clock()
            return
        deadline = self._t0_wall + (t_data - self._t0_data) / self.rate_factor
        remaining = deadline - self._clock()
        if remaining <= 0.0:
            self.late += remaining < -1e-3
            return
        # time.sleep overshoots by ~0.1 ms on Linux: fine for pacing, and no CPU burnt spinning.
        self._sleep(remaining)
