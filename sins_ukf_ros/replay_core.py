"""The replay node's logic without ROS: a data source (an iterator of :class:`ReplayItem`, and
of :class:`AidingItem` for the simulated GNSS and wheel odometry, in data-time order) and a pacer
that turns data time into wall-clock deadlines.

The source and the publishing loop are separate so another source (a bag) can feed the
same loop: anything yielding :class:`ReplayItem` (and :class:`AidingItem`) works.
"""

from __future__ import annotations

import dataclasses
import heapq
import math
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sins_ukf_core import earth
from sins_ukf_core import quaternion as quat
from sins_ukf_core.constants import DEG
from sins_ukf_core.parameters import nearest_names
from sins_ukf_core.sim.aiding import GnssFixes, GnssReceiver, WheelOdometer, WheelSpeeds
from sins_ukf_core.sim.imu import ImuData, SimulatedImu
from sins_ukf_core.sim.imu_profile import ImuProfile
from sins_ukf_core.sim.trajectories import trajectory_from_config

from . import conversions as cv
from . import inputs
from .inputs.simulated import UNMEASURED_VARIANCE, AidingItem, twist_covariance
from .params import ReplayOptions

__all__ = ["UNMEASURED_VARIANCE", "AidingItem", "twist_covariance"]  # where the replay's users find them

TRAJECTORY_KEYS = {
    # key: ROS parameter type name ("double", "double_array", "pulses")
    "lat_deg": "double", "lon_deg": "double", "h_m": "double", "duration_s": "double",
    "v0_enu_m_s": "double_array", "a_enu_m_s2": "double_array", "rpy0_deg": "double_array",
    "w_eb_b_rad_s": "double_array", "initial_speed_m_s": "double", "initial_heading_deg": "double",
    "accel_pulses_m_s2": "pulses", "turn_rate_pulses_deg_s": "pulses", "flight_path_pulses_deg": "pulses",
    "roll_pulses_deg": "pulses", "pitch_pulses_deg": "pulses", "turn_gravity_m_s2": "double",
    # ground_vehicle, stop_and_go (sins_ukf_core.sim.trajectory_aided)
    "initial_rest_s": "double", "turn_lean_fraction": "double", "stance_s": "double", "swing_s": "double",
    "stride_m": "double", "lift_m": "double", "pitch_deg": "double", "turn_deg_per_stride": "double",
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
            nearest = nearest_names([key], ["type", *TRAJECTORY_KEYS])
            raise ValueError(f"trajectory.{key}: unknown key{nearest}")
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


def fill_aiding(msg: Any, item: AidingItem, sec: int, nanosec: int, p: ReplayOptions) -> Any:
    """The message of a simulated aiding item, as the replay node publishes it and record_sim
    records it (its kind's ``fill``, :mod:`sins_ukf_ros.inputs`)."""
    return inputs.kind(item.kind).fill(msg, item, sec, nanosec, p)


def spans(name: str, flat: Sequence[float]) -> list[tuple[float, float]]:
    """``(start_s, end_s)`` pairs of a flat ``[start, end, start, end, ...]`` parameter (s; the
    simulator checks each)."""
    values = [float(v) for v in flat]
    if len(values) % 2:
        raise ValueError(f"{name}: {len(values)} numbers, expected pairs (start_s, end_s)")
    return list(zip(values[::2], values[1::2], strict=True))


def aiding_sensors(p: ReplayOptions) -> tuple[GnssReceiver | None, WheelOdometer | None]:
    """The simulated GNSS receiver (for ``publish_fix`` or ``publish_gnss_velocity``) and wheel
    odometer (``publish_wheel_odometry``) the replay options describe, or None; ValueError on a
    bad combination."""
    receiver = odometer = None
    if p.publish_fix or p.publish_gnss_velocity:
        (h, v), (ch, cvert) = p.fix_std_m, p.fix_correlated_std_m
        receiver = GnssReceiver(
            rate_hz=p.fix_rate_hz, horizontal_std_m=h, vertical_std_m=v, correlated_horizontal_std_m=ch,
            correlated_vertical_std_m=cvert, correlation_time_s=p.fix_correlation_time_s,
            outages_s=spans("fix_outages_s", p.fix_outages_s), outlier_probability=p.fix_outlier_probability,
            outlier_std_m=p.fix_outlier_std_m, lever_arm_b_m=p.gnss_lever_arm_m,
            velocity_std_m_s=p.gnss_velocity_std_m_s)
    if p.publish_wheel_odometry:
        if any(p.wheel_lever_arm_m) and p.wheel_frame_id in ("", p.base_link_frame):
            # The twist is the odometer point's: base_link's origin moves otherwise when turning.
            raise ValueError("wheel_lever_arm_m: off base_link's origin needs a wheel_frame_id of its own")
        odometer = WheelOdometer(rate_hz=p.wheel_rate_hz, speed_std_m_s=p.wheel_std_m_s,
                                 scale_error=p.wheel_scale_error, slip_probability=p.wheel_slip_probability,
                                 slip_std_m_s=p.wheel_slip_std_m_s, lever_arm_b_m=p.wheel_lever_arm_m,
                                 outages_s=spans("wheel_outages_s", p.wheel_outages_s))
    return receiver, odometer


@dataclass
class SimulatedAiding:
    """Aiding readings of one run on the IMU's truth (:mod:`sins_ukf_core.sim.aiding`): GNSS
    ``fixes`` (published as fixes where ``publish_fix``, as velocities where
    ``publish_gnss_velocity``) and wheel ``speeds``, either None; ``wheel_frame_id`` the wheel
    odometry's ``child_frame_id``."""

    fixes: GnssFixes | None
    publish_fix: bool
    publish_gnss_velocity: bool
    speeds: WheelSpeeds | None
    wheel_frame_id: str

    def kinds(self) -> list[inputs.InputKind]:
        """The input kinds this run simulates messages of (each kind's ``simulate`` says)."""
        return [k for k in inputs.kinds().values() if k.simulate is not None and k.simulate(self) is not None]

    def items(self) -> Iterator[AidingItem]:
        """Every message in data-time order (a fix before its velocity at the same epoch: the kinds'
        order in the registry)."""
        return heapq.merge(*(k.simulate(self) for k in self.kinds()), key=lambda item: item.t_s)


def simulated_aiding(trajectory: Any, duration_s: float, p: ReplayOptions, seed: int = 1,
                     run: int = 0) -> SimulatedAiding | None:
    """The aiding readings ``p`` asks for over ``(0, duration_s]`` of ``trajectory`` (s), run ``run``
    of ``seed`` (the simulator's streams: independent of the IMU's and of each other), or None."""
    receiver, odometer = aiding_sensors(p)
    if receiver is None and odometer is None:
        return None
    # Run i is element i of a batch of i + 1 runs (the simulators' contract): its own streams.
    runs = run + 1 if run else None
    fixes = speeds = None
    if receiver is not None:
        fixes = receiver.fixes(trajectory, duration_s, seed, runs)
        if runs:
            fixes = dataclasses.replace(fixes, lla=fixes.lla[run], v_enu_m_s=fixes.v_enu_m_s[run],
                                        outlier=fixes.outlier[run])
    if odometer is not None:
        speeds = odometer.speeds(trajectory, duration_s, seed, runs)
        if runs:
            speeds = dataclasses.replace(speeds, speed_m_s=speeds.speed_m_s[run], slip=speeds.slip[run],
                                         scale_error=float(speeds.scale_error[run]))
    return SimulatedAiding(fixes, p.publish_fix, p.publish_gnss_velocity, speeds,
                           p.wheel_frame_id or p.base_link_frame)


@dataclass
class SimulatedSource:
    """Simulated ADIS16354 data as :class:`ReplayItem` s, with the simulated aiding (or None)
    interleaved as :class:`AidingItem` s (see :meth:`items`)."""

    data: ImuData
    truth_n: dict[str, np.ndarray]
    accel_covariance: np.ndarray | None
    gyro_covariance: np.ndarray | None
    origin_lla_deg: tuple[float, float, float]
    aiding: SimulatedAiding | None = None

    def __len__(self) -> int:
        return len(self.data.t)

    def items(self, truth_divider: int = 1) -> Iterator[ReplayItem | AidingItem]:
        """Every reading in order, the truth on every ``truth_divider``-th one (0: never); the aiding
        messages among them by data time, each after a reading of the same time (the reading the
        estimator integrates up to it)."""
        if self.aiding is None:
            return self._imu_items(truth_divider)
        return heapq.merge(self._imu_items(truth_divider), self.aiding.items(), key=lambda item: item.t_s)

    def _imu_items(self, truth_divider: int) -> Iterator[ReplayItem]:
        d, tn = self.data, self.truth_n
        for k in range(len(d.t)):
            truth = None
            if truth_divider and k % truth_divider == 0:
                truth = cv.truth_odometry_fields(tn["p_n"][k], tn["q_nb"][k], tn["v_b"][k], tn["w_eb_b"][k])
            yield ReplayItem(float(d.t[k]), d.accel_b[k], d.gyro_b[k], self.accel_covariance,
                             self.gyro_covariance, None, truth)


def simulated_source(trajectory: Mapping[str, Any], profile: ImuProfile | None = None, mode: str = "real",
                     seed: int = 1, run: int = 0, output_rate_hz: float | None = None,
                     duration_s: float | None = None, with_covariance: bool = True,
                     aiding: ReplayOptions | None = None) -> SimulatedSource:
    """Simulate the readings of ``trajectory`` (a ``trajectory_from_config`` mapping).

    ``output_rate_hz`` None: the device path (819.2 Hz); ``duration_s`` None: the trajectory's.
    Covariances are the simulator's per-sample noise std squared (zero, i.e. unknown, in
    ``perfect`` mode). The truth is in the ENU frame at the trajectory's start point. ``aiding``:
    the replay options whose ``publish_fix``, ``publish_gnss_velocity``, ``publish_wheel_odometry``
    add those sensors' readings (:func:`simulated_aiding`, same seed and run) up to the last reading.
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
    simulated = None if aiding is None else simulated_aiding(traj, float(data.t[-1]), aiding, seed, run)
    return SimulatedSource(data, truth_in_enu(data, *origin), accel_cov, gyro_cov, origin, simulated)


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
