"""The start of every batch: the state each run's filter starts from and the P0 it is given.

Each run starts at the truth minus an error drawn from the P0 the filter is given (so NEES is
meaningful), the same draws for every formulation and layout: run ``i`` draws from the study's
own stream ``SeedSequence(seed, spawn_key=(i, purpose))`` (the initial navigation errors, the
calibration residuals), so it is the same whatever the number of runs and E1/E2/E3/E6 share them.
"""

from __future__ import annotations

import math

import numpy as np

from .. import quaternion as quat
from ..constants import DEG
from ..sim.imu import ImuData
from ..sim.imu_profile import ImuProfile
from ..state import StateLayout, strapdown_layout
from .config import BatchSpec, StudyConfig

__all__ = ["initial_state"]

_PURPOSE_INITIAL_ERROR = 1000
_PURPOSE_CALIBRATION = 1001


def _study_normal(seed: int, runs: int, purpose: int, size: int) -> np.ndarray:
    """Standard normals ``(runs, size)``, run ``i`` from ``SeedSequence(seed, spawn_key=(i, purpose))``."""
    return np.stack([np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(i, purpose)))
                     .standard_normal(size) for i in range(runs)])


def _sensor_error_spreads(profile: ImuProfile) -> dict[str, float]:
    """Run-to-run spreads of the simulator's eq. 7 errors at t = 0 (1 sigma, SI)."""
    return {
        "accel_scale": profile.accel_scale_factor_std,
        "gyro_scale": profile.gyro_scale_factor_std,
        "accel_bias_m_s2": math.hypot(profile.accel_turn_on_bias_std_m_s2, profile.accel_bias_stability_m_s2),
        "gyro_bias_rad_s": math.hypot(profile.gyro_turn_on_bias_std_rad_s, profile.gyro_bias_stability_rad_s),
    }


def _sensor_error_prior(config: StudyConfig, spec: BatchSpec,
                        data: ImuData) -> tuple[dict[str, float], dict[str, np.ndarray]]:
    """The 28-state filter's prior on the eq. 7 errors at t = 0: its std per error (SI) and each
    run's estimate (runs, 3). ``calibrated``: the truth plus a residual of
    ``calibration_residual_fraction`` of the run-to-run spread; ``none``: zero, the whole spread."""
    runs = data.accel_b.shape[0]
    spread = _sensor_error_spreads(config.profile)
    true_errors = {"accel_scale": data.accel_scale, "gyro_scale": data.gyro_scale,
                   "accel_bias_m_s2": data.accel_bias_b[:, 0, :],
                   "gyro_bias_rad_s": data.gyro_bias_b[:, 0, :]}
    if spec.sensor_error_prior == "calibrated":
        fraction = config.calibration_residual_fraction
        residual = _study_normal(config.seed, runs, _PURPOSE_CALIBRATION, 12)
        prior_std = {k: fraction * v for k, v in spread.items()}
        estimate = {k: true_errors[k] + prior_std[k] * residual[:, 3 * i:3 * i + 3]
                    for i, k in enumerate(spread)}
    else:
        prior_std = dict(spread)
        estimate = {k: np.zeros((runs, 3)) for k in spread}
    return prior_std, estimate


_PRIOR_KEYS = {"s_a": "accel_scale", "s_g": "gyro_scale", "b_a": "accel_bias_m_s2", "b_g": "gyro_bias_rad_s"}
"""The sensor-error blocks of the layouts and their keys in :func:`_sensor_error_prior`."""


def initial_state(config: StudyConfig, spec: BatchSpec, data: ImuData, r_accel: float,
                  r_gyro: float) -> tuple[np.ndarray, np.ndarray]:
    """Start state ``(B, n_x)`` and its covariance ``(B, m, m)`` in multiplicative error coordinates.

    Navigation states: truth minus an error drawn from ``N(0, P0)`` (so ``truth - estimate``
    is that draw), the same draw for every formulation. Sensor-error states (15, 21, 28): the
    prior of :func:`_sensor_error_prior`, the same draws for every layout that has the block.
    ``r_accel``, ``r_gyro``: the per-sample noise variances of the readings (m^2/s^4, rad^2/s^2).
    Then by formulation:

    - measurement (16, 28): ``f_b``, ``w_ib_b`` from the first reading, corrected by the prior
      (:func:`_measured_start`), with their P0 rows and correlations;
    - input (15, 21): no ``f_b``, ``w_ib_b`` states: the first reading is carried raw with its
      variance (the filter corrects it by its own sensor-error estimates, and its noise enters as
      process noise over the first interval), so P0 is the navigation block and the sensor-error
      prior, uncorrelated.
    """
    runs = data.accel_b.shape[0]
    truth = data.truth
    std = config.initial_std
    layout = strapdown_layout(spec.states, "multiplicative")
    state, err = layout.state, layout.error
    nav = slice(err.r_e.start, err.q_eb.stop)
    nav_std = np.array([std["position_m"]] * 3 + [std["velocity_m_s"]] * 3 + [std["attitude_deg"] * DEG] * 3)
    e_nav = _study_normal(config.seed, runs, _PURPOSE_INITIAL_ERROR, nav.stop - nav.start) * nav_std
    x0 = np.zeros((runs, layout.state_dim))
    x0[:, state.r_e] = truth.r_e[0] - e_nav[:, err.r_e]
    x0[:, state.v_e] = truth.v_e[0] - e_nav[:, err.v_e]
    x0[:, state.q_eb] = quat.multiply(truth.q_eb[0], quat.exp(-e_nav[:, err.q_eb]))
    diagonal = np.arange(layout.error_dim)
    p0 = np.zeros((runs, layout.error_dim, layout.error_dim))
    p0[:, diagonal[nav], diagonal[nav]] = nav_std**2
    readings = np.concatenate((data.accel_b[:, 0, :], data.gyro_b[:, 0, :]), axis=-1)
    prior_std, estimate = _sensor_error_prior(config, spec, data) if spec.has_sensor_errors else ({}, {})
    for block, key in _PRIOR_KEYS.items():
        if block in layout:
            x0[:, state[block]] = estimate[key]
            p0[:, diagonal[err[block]], diagonal[err[block]]] = prior_std[key] ** 2
    if "reading" in layout:
        x0[:, state.reading] = readings
        x0[:, state.reading_variance] = [r_accel] * 3 + [r_gyro] * 3
    else:
        _measured_start(layout, x0, p0, readings, prior_std, estimate, r_accel, r_gyro)
    return x0, p0


def _measured_start(layout: StateLayout, x0: np.ndarray, p0: np.ndarray, readings: np.ndarray,
                    prior_std: dict[str, float], estimate: dict[str, np.ndarray], r_accel: float,
                    r_gyro: float) -> None:
    """The measurement formulation's ``f_b``, ``w_ib_b`` (in place): the first reading ``y``
    corrected by the sensor-error prior, ``f = (y - b_hat) / (1 + s_hat)`` (16 states: ``y``
    itself), whose error ``-(e_s f + e_b + n) / (1 + s_hat)`` gives the P0 rows and the
    correlations with the sensor-error states."""
    state, err = layout.state, layout.error
    if "sensor_errors" not in layout:
        diagonal = np.arange(layout.error_dim)
        x0[:, state.measured] = readings
        p0[:, diagonal[err.f_b], diagonal[err.f_b]] = r_accel
        p0[:, diagonal[err.w_ib_b], diagonal[err.w_ib_b]] = r_gyro
        return
    for rates, r_noise, s_key, b_key, blocks in (
            (readings[:, :3], r_accel, "accel_scale", "accel_bias_m_s2", ("f_b", "s_a", "b_a")),
            (readings[:, 3:], r_gyro, "gyro_scale", "gyro_bias_rad_s", ("w_ib_b", "s_g", "b_g"))):
        gain = 1.0 + estimate[s_key]
        rate_hat = (rates - estimate[b_key]) / gain
        x0[:, state[blocks[0]]] = rate_hat
        var_s, var_b = prior_std[s_key] ** 2, prior_std[b_key] ** 2
        i_rate, i_s, i_b = (err[block].start for block in blocks)
        for axis in range(3):
            a, s, b = i_rate + axis, i_s + axis, i_b + axis
            g = gain[:, axis]
            p0[:, a, a] = (rate_hat[:, axis] ** 2 * var_s + var_b + r_noise) / g**2
            p0[:, a, s] = p0[:, s, a] = -rate_hat[:, axis] * var_s / g
            p0[:, a, b] = p0[:, b, a] = -var_b / g
