"""Fault scenarios: a clean aided run with one fault injected, scored against the truth.

A still ADIS16354 (or the ground vehicle's drive, :class:`~.trajectory_aided.GroundVehicle`) read at
``rate_hz``, GNSS fixes at 1 Hz (1.5 m horizontal, 3 m vertical, white) and, while driving, GNSS
velocity (0.1 m/s) or wheel speed (0.05 m/s at 20 Hz; standing still too with ``aid="wheel"``, a
parked car's odometer, while the default ``aid`` adds nothing to a still run's fixes); the default
filter (21 states, ``imu_role`` input; driving, ``heading_from_course`` as a car's user sets it)
started at the truth with the readings' own noise, each reading passed with its receive time
(``arrival_s``: the truth's time, as a node's clock would see it). One fault (:class:`Fault`), from
``start_s`` for ``duration_s``, of one of three families:

- on the readings (inside the part's range: the filter cannot tell them from motion):
  ``gyro_burst`` adds ``value`` rad/s, ``accel_burst`` ``value`` m/s^2, to every axis;
  ``reading_covariance``: the readings carry their own covariance ``value * I`` (m^2/s^4, rad^2/s^2);
- on the stamps: ``stamp_outlier``: the first reading at or after ``start_s`` stamped ``value`` s off
  (one message, as a driver's glitch); ``clock_step``: every stamp from ``start_s`` on, the IMU's and
  the aiding sources' alike, ``value`` s off (an NTP step, two recordings one after the other);
- on the aiding messages in the window: ``fix_glitch``: fixes ``value`` m east of where the receiver
  put them (in range, plausible); ``fix_covariance``: fixes declaring ``value * I`` m^2;
  ``fix_indefinite``: fixes declaring an indefinite covariance (eigenvalues 3, -1, 1 times
  ``value`` m^2); ``wheel_negative_std``: wheel speeds declaring a std of ``-value`` m/s (driving,
  ``aid="wheel"``); ``first_fix_latitude``: the first fix at latitude ``value`` deg, the filter
  starting at the first fix with the datum there (``init_position`` and ``datum`` ``first_fix``).

:func:`fault_run` returns, per sampled epoch, the truth's error of the estimate and the published
std (ENU at the start point, position m and velocity m/s), for the tests
(``test/test_health.py``) and the bench's table (``bench/faults.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import earth
from .. import quaternion as quat
from ..config import EstimatorConfig
from ..constants import DEG
from ..estimator import Estimator
from .aiding import GnssReceiver, WheelOdometer
from .imu import ImuData, SimulatedImu
from .trajectory import stationary
from .trajectory_aided import GroundVehicle

READING_FAULTS = ("gyro_burst", "accel_burst", "reading_covariance")
STAMP_FAULTS = ("stamp_outlier", "clock_step")
MESSAGE_FAULTS = ("fix_glitch", "fix_covariance", "fix_indefinite", "wheel_negative_std",
                  "first_fix_latitude")
FAULT_KINDS = ("none", *READING_FAULTS, *STAMP_FAULTS, *MESSAGE_FAULTS)
MOTIONS = ("still", "driving")
DRIVING_AIDS = ("gnss_velocity", "wheel")


@dataclass(frozen=True)
class Fault:
    """One fault: ``kind`` one of :data:`FAULT_KINDS`, from ``start_s`` for ``duration_s`` (s), of size
    ``value`` in the kind's unit (the module docstring)."""

    kind: str = "none"
    start_s: float = 20.0
    duration_s: float = 1.0
    value: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise ValueError(f"kind: {self.kind!r} is not one of {FAULT_KINDS}")


@dataclass(frozen=True)
class FaultRun:
    """A scored run: ``t`` (N,) s sampled epochs; ``position_error_m``, ``position_std_m`` (N, 3)
    ENU at the start point (estimate less truth, the published std); ``velocity_error_m_s``,
    ``velocity_std_m_s`` likewise; ``estimator`` as it ended (its counters)."""

    t: np.ndarray
    position_error_m: np.ndarray
    position_std_m: np.ndarray
    velocity_error_m_s: np.ndarray
    velocity_std_m_s: np.ndarray
    estimator: Estimator
    start_r_e: np.ndarray
    """The truth's first position, ECEF (m): where the datum belongs."""

    def normalised_error(self) -> np.ndarray:
        """(N,) the largest error in published stds, ``|error| / std``, over the ENU axes of position
        and velocity."""
        return np.maximum(np.max(np.abs(self.position_error_m) / self.position_std_m, axis=-1),
                          np.max(np.abs(self.velocity_error_m_s) / self.velocity_std_m_s, axis=-1))

    def inside_3_sigma(self) -> np.ndarray:
        """(N,) whether the truth is inside 3 sigma on every ENU axis of position and velocity."""
        return self.normalised_error() <= 3.0

    def horizontal_error_m(self) -> np.ndarray:
        """(N,) horizontal position error, m."""
        return np.hypot(self.position_error_m[:, 0], self.position_error_m[:, 1])

    def datum_offset_m(self) -> float:
        """How far the estimator's ENU origin is from the truth's start point, m."""
        return float(np.linalg.norm(self.estimator.origin_r_e - self.start_r_e))


def faulty_readings(imu_data: ImuData, fault: Fault) -> tuple[np.ndarray, np.ndarray]:
    """The readings ``(accel_b, gyro_b)`` with ``fault`` added (copies)."""
    accel_b, gyro_b = imu_data.accel_b.copy(), imu_data.gyro_b.copy()
    burst = _window(imu_data.t, fault)
    if fault.kind == "gyro_burst":
        gyro_b[burst] += fault.value
    elif fault.kind == "accel_burst":
        accel_b[burst] += fault.value
    return accel_b, gyro_b


def _window(t: np.ndarray | float, fault: Fault) -> np.ndarray | bool:
    return (t >= fault.start_s) & (t < fault.start_s + fault.duration_s)


def faulty_stamps(t: np.ndarray, fault: Fault) -> np.ndarray:
    """The readings' stamps (s) with a stamp fault (the truth's times ``t`` otherwise)."""
    stamps = t.copy()
    if fault.kind == "clock_step":
        stamps[t >= fault.start_s] += fault.value
    elif fault.kind == "stamp_outlier":
        stamps[np.argmax(t >= fault.start_s)] += fault.value
    return stamps


def _faulty_message(est: Estimator, fault: Fault, t: float, sensor: str, args: tuple):
    """One aiding message's observation (``args``: its builder's), with a message or stamp fault."""
    if fault.kind == "clock_step" and t >= fault.start_s:
        t += fault.value
    elif _window(t, fault) and sensor == "fix":
        lat, lon, h, cov = args
        if fault.kind == "fix_glitch":
            east_e = earth.dcm_ecef_from_enu(lat, lon)[:, 0]
            lat, lon, h = earth.ecef_to_geodetic(earth.geodetic_to_ecef(lat, lon, h) + fault.value * east_e)
        elif fault.kind == "fix_covariance":
            cov = fault.value * np.eye(3)
        elif fault.kind == "fix_indefinite":
            cov = fault.value * np.array([[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
        args = lat, lon, h, cov
    elif _window(t, fault) and sensor == "wheel" and fault.kind == "wheel_negative_std":
        args = args[0], -fault.value
    build = {"fix": est.aiding.fix, "velocity": est.aiding.velocity_enu, "wheel": est.aiding.wheel_speed}
    return build[sensor](t, *args)


def start_config(trajectory, imu_data: ImuData, **overrides) -> EstimatorConfig:
    """The default filter started at the truth's first epoch, with the readings' noise."""
    truth = imu_data.truth
    v_n = earth.dcm_ecef_from_enu(trajectory.lat_deg * DEG, trajectory.lon_deg * DEG).T @ truth.v_e[0]
    rpy = quat.to_rpy(quat.multiply(quat.conjugate(trajectory.q_en), truth.q_eb[0])) / DEG
    values = dict(initial_latitude_deg=trajectory.lat_deg, initial_longitude_deg=trajectory.lon_deg,
                  initial_height_m=trajectory.h_m, initial_velocity_enu_m_s=list(v_n),
                  initial_rpy_deg=list(rpy), accel_noise_std_m_s2=imu_data.accel_noise_std_m_s2,
                  gyro_noise_std_rad_s=imu_data.gyro_noise_std_rad_s)
    values.update(overrides)
    return EstimatorConfig(**values)


def _observations(est: Estimator, trajectory, duration_s: float, motion: str, aid: str, seed: int,
                  fault: Fault) -> list:
    """``(arrival, observation)`` of every aiding message, in arrival order (the truth's time)."""
    fixes = GnssReceiver().fixes(trajectory, duration_s, seed=seed + 100)
    messages = [(t, "fix", (*lla, cov)) for t, lla, cov in zip(fixes.t, fixes.lla, fixes.covariance_enu_m2,
                                                                strict=True)]
    if fault.kind == "first_fix_latitude":
        t, _, (_, lon, h, cov) = messages[0]
        messages[0] = (t, "fix", (fault.value * DEG, lon, h, cov))
    if motion == "driving" and aid == "gnss_velocity":
        messages += [(t, "velocity", (v, lla[0], lla[1], cov)) for t, v, lla, cov in zip(
            fixes.t, fixes.v_enu_m_s, fixes.lla, fixes.velocity_covariance_enu, strict=True)]
    elif aid == "wheel":
        odometer = WheelOdometer(rate_hz=20.0, speed_std_m_s=0.05)
        wheel = odometer.speeds(trajectory, duration_s, seed=seed + 200)
        messages += [(t, "wheel", (v, wheel.std_m_s)) for t, v in zip(wheel.t, wheel.speed_m_s, strict=True)]
    messages.sort(key=lambda message: message[0])
    return [(t, _faulty_message(est, fault, t, sensor, args)) for t, sensor, args in messages]


def fault_run(fault: Fault = Fault(), motion: str = "still", duration_s: float = 60.0, seed: int = 1,
              rate_hz: float = 200.0, aid: str = "gnss_velocity", every: int = 20,
              **config_overrides) -> FaultRun:
    """A clean aided run of ``duration_s`` (s) with ``fault`` injected (the module docstring);
    ``motion`` one of :data:`MOTIONS`, ``aid`` (driving) one of :data:`DRIVING_AIDS`; sampled every
    ``every`` readings; ``config_overrides`` go to the filter's config."""
    if motion not in MOTIONS or aid not in DRIVING_AIDS:
        raise ValueError(f"motion {motion!r} / aid {aid!r}: expected one of {MOTIONS} / {DRIVING_AIDS}")
    trajectory = (stationary(duration_s=duration_s) if motion == "still"
                  else GroundVehicle(duration_s=duration_s))
    imu_data = SimulatedImu(mode="real", seed=seed).generate(trajectory, duration_s, output_rate_hz=rate_hz)
    accel_b, gyro_b = faulty_readings(imu_data, fault)
    stamps = faulty_stamps(imu_data.t, fault)
    reading_r = np.eye(6) * fault.value if fault.kind == "reading_covariance" else None
    if fault.kind == "first_fix_latitude":
        config_overrides = {"init_position": "first_fix", "datum": "first_fix", **config_overrides}
    if motion == "driving":
        # A car: its course is its heading, as its user would say (heading_from_course).
        config_overrides = {"heading_from_course": True, **config_overrides}
    est = Estimator(start_config(trajectory, imu_data, **config_overrides))
    pending = _observations(est, trajectory, duration_s, motion, aid, seed, fault)
    c_en, samples = est.c_en, []
    for k, t in enumerate(imu_data.t):
        while pending and pending[0][0] <= t:
            est.fuse(pending.pop(0)[1])
        est.step(stamps[k], accel_b[k], gyro_b[k], reading_r if _window(t, fault) else None, arrival_s=t)
        if est.initialised and k % every == 0:
            sol = est.solution()
            samples.append((t, (sol.r_e - imu_data.truth.r_e[k]) @ c_en,
                            np.sqrt(np.diag(c_en.T @ sol.cov_r_e @ c_en)),
                            (sol.v_e - imu_data.truth.v_e[k]) @ c_en,
                            np.sqrt(np.diag(c_en.T @ sol.cov_v_e @ c_en))))
    columns = [np.array(column) for column in zip(*samples, strict=True)]
    return FaultRun(*columns, estimator=est, start_r_e=imu_data.truth.r_e[0])
