"""The study's statistics: per-epoch statistics over the runs, the NEES interval, the power-law
fit and the knee rule.

Per epoch, over the runs of a batch:

- RMSE of the 3-D position, velocity and attitude error norms, ``sqrt(mean_runs |e|^2)``;
- the spread ``std_runs |e|`` (the +-1 sigma band of the figures);
- the filter's own predicted RMS error, ``sqrt(mean_runs trace P_block)``;
- average NEES per block, ``mean_runs e^T P_block^-1 e`` (3 degrees of freedom each).

Errors are ``truth - estimate`` in the multiplicative coordinates of the library:
``dr_e``, ``dv_e`` (ECEF, m and m/s) and ``dtheta_b = log(q_hat^* o q_true)`` (body axes, rad),
so ``q_true = q_hat o exp(dtheta_b)``; the additive-quaternion covariance is mapped onto
``dtheta_b`` as :meth:`StrapdownModel.error_covariance` does.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.stats import chi2

from .. import quaternion as quat
from ..constants import DEG
from ..mechanization import StrapdownModel
from ..state import strapdown_layout

__all__ = ["STAT_COLUMNS", "STAT_COLUMNS_SENSOR_ERRORS", "attitude_error_b", "epoch_statistics",
           "fit_power_law", "knee_dt", "nees_interval"]

STAT_COLUMNS = ("pos_rmse_m", "pos_err_std_m", "pos_sigma_m", "vel_rmse_m_s", "vel_err_std_m_s",
                "vel_sigma_m_s", "att_rmse_deg", "att_err_std_deg", "att_sigma_deg",
                "nees_pos", "nees_vel", "nees_att")
STAT_COLUMNS_SENSOR_ERRORS = ("accel_bias_err_rms_m_s2", "accel_bias_sigma_m_s2",
                              "gyro_bias_err_rms_deg_s", "gyro_bias_sigma_deg_s")
"""The bias columns of a filter with sensor-error states (15, 21, 28)."""


def attitude_error_b(q_hat_eb: np.ndarray, q_true_eb: np.ndarray) -> np.ndarray:
    """``dtheta_b = log(q_hat^* o q_true)`` (rad, body axes), ``(..., 4)`` -> ``(..., 3)``."""
    return quat.log(quat.multiply(quat.conjugate(q_hat_eb), q_true_eb))


def nees_interval(runs: int, dof: int = 3, probability: float = 0.95) -> tuple[float, float]:
    """Two-sided interval of the average NEES over ``runs`` runs of a consistent filter."""
    tail = 0.5 * (1.0 - probability)
    return (float(chi2.ppf(tail, dof * runs) / runs), float(chi2.ppf(1.0 - tail, dof * runs) / runs))


def fit_power_law(t_s: np.ndarray, y: np.ndarray, t_start_s: float, t_end_s: float | None = None,
                  samples: int = 60) -> tuple[float, float]:
    """Least-squares fit ``y = c t^p`` in log-log over ``[t_start_s, t_end_s]``: ``(p, c)``.

    ``t_s``, ``y`` (N,) increasing times and positive values; the fit uses ``samples``
    log-spaced points (interpolated), so every decade weighs the same.
    """
    t_end_s = float(t_s[-1]) if t_end_s is None else t_end_s
    if not 0 < t_start_s < t_end_s:
        raise ValueError(f"fit_power_law: need 0 < t_start_s < t_end_s, got {t_start_s}, {t_end_s}")
    tt = np.geomspace(t_start_s, t_end_s, samples)
    yy = np.interp(tt, t_s, y)
    slope, intercept = np.polyfit(np.log(tt), np.log(yy), 1)
    return float(slope), float(math.exp(intercept))


def knee_dt(dt_values_s: Sequence[float], rmse_m: Sequence[float], tolerance: float) -> float:
    """The largest ``dt`` such that every ``dt`` up to it has an RMSE within ``(1 + tolerance)``
    of the RMSE at the smallest ``dt`` (a faster rate buys less than ``tolerance``)."""
    order = np.argsort(dt_values_s)
    dts, values = np.asarray(dt_values_s, float)[order], np.asarray(rmse_m, float)[order]
    knee = dts[0]
    for dt, value in zip(dts, values, strict=True):
        if value > (1.0 + tolerance) * values[0]:
            break
        knee = dt
    return float(knee)


def _norm_stats(e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """RMSE over runs and std over runs of the error norm; ``e`` (c, B, 3) -> two (c,)."""
    norm2 = np.einsum("...i,...i->...", e, e)
    return np.sqrt(norm2.mean(axis=-1)), np.sqrt(norm2).std(axis=-1)


def _nees(e: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """Average NEES over runs, ``e`` (c, B, 3), ``cov`` (c, B, 3, 3) -> (c,)."""
    solved = np.linalg.solve(cov, e[..., None])[..., 0]
    return np.einsum("...i,...i->...", e, solved).mean(axis=-1)


def epoch_statistics(model: StrapdownModel, x: np.ndarray, p_nav: np.ndarray, p_diag: np.ndarray,
                     truth_r_e: np.ndarray, truth_v_e: np.ndarray, truth_q_eb: np.ndarray,
                     accel_bias_b: np.ndarray | None = None,
                     gyro_bias_b: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Statistics over the runs of ``c`` epochs (columns of :data:`STAT_COLUMNS`, each (c,)).

    ``x`` (c, B, n_x) states; ``p_nav`` (c, B, k, k) leading block of the filter covariance
    (9 x 9 multiplicative, 10 x 10 additive: see :meth:`StrapdownModel.error_covariance`); ``p_diag``
    (c, B, m) its diagonal; truth ``r_e``,
    ``v_e`` (c, 3), ``q_eb`` (c, 4); for a filter with sensor-error states (15, 21, 28) the true
    total biases (c, B, 3).
    """
    layout = strapdown_layout(model.states, model.attitude)
    state = layout.state
    # Position, velocity and attitude errors in the multiplicative coordinates, whatever the filter's.
    nav_error = strapdown_layout(model.states, "multiplicative").error
    p_err = model.error_covariance(x, p_nav, size=nav_error.q_eb.stop)
    covs = tuple(p_err[..., nav_error[b], nav_error[b]] for b in ("r_e", "v_e", "q_eb"))
    errors = (truth_r_e[:, None, :] - x[..., state.r_e], truth_v_e[:, None, :] - x[..., state.v_e],
              attitude_error_b(x[..., state.q_eb], truth_q_eb[:, None, :]))
    out: dict[str, np.ndarray] = {}
    blocks = (("pos", "m", 1.0), ("vel", "m_s", 1.0), ("att", "deg", 1.0 / DEG))
    for (prefix, unit, scale), e, c_block in zip(blocks, errors, covs, strict=True):
        rmse, spread = _norm_stats(e)
        out[f"{prefix}_rmse_{unit}"] = rmse * scale
        out[f"{prefix}_err_std_{unit}"] = spread * scale
        out[f"{prefix}_sigma_{unit}"] = np.sqrt(np.trace(c_block, axis1=-2, axis2=-1).mean(axis=-1)) * scale
        out[f"nees_{prefix}"] = _nees(e, c_block)
    if "sensor_errors" in layout:
        # p_diag is in the filter's own error coordinates: the layout's, not nav_error's.
        for label, true_bias, block, scale in (("accel_bias", accel_bias_b, "b_a", 1.0),
                                               ("gyro_bias", gyro_bias_b, "b_g", 1.0 / DEG)):
            unit = "m_s2" if label == "accel_bias" else "deg_s"
            e = true_bias - x[..., state[block]]
            out[f"{label}_err_rms_{unit}"] = np.sqrt(np.einsum("...i,...i->...", e, e).mean(axis=-1)) * scale
            out[f"{label}_sigma_{unit}"] = np.sqrt(p_diag[..., layout.error[block]].sum(axis=-1)
                                                   .mean(axis=-1)) * scale
    return out
