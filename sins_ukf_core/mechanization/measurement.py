"""The paper's formulation: the IMU readings are the filter's measurements.

State (:mod:`sins_ukf_core.state`, 16 and 28): position, velocity, attitude, the specific force
``f_b`` and inertial rate ``w_ib_b`` as random walks (``df_b/dt = w_f``, ``dw_ib_b/dt = w_w``)
and, for 28 states, the sensor errors ``s_a``, ``s_g``, ``b_a``, ``b_g`` (random walks).

Measurements ``y = [accelerometer (m/s^2), gyro (rad/s)]`` in body axes: 16 states
``y = [f_b, w_ib_b] + v`` (``H = [0 I]``: the direct update); 28 states eq. 8,
``y_a = (1 + s_a) f_b + b_a + v_a``, ``y_g = (1 + s_g) w_ib_b + b_g + v_g`` (the unscented one).

The order of a step decides the order in ``dt``:

- ``study`` (the paper's): predict over ``[t_prev, t]`` with ``f_b``, ``w_ib_b`` held at the
  previous posterior, then update with the reading at ``t``. The reading acts one interval late.
- ``second_order`` and ``rk4``: the random walks' noise first, then the update with the reading
  at ``t`` (``f_b``, ``w_ib_b`` are now the estimates at ``t``; position, velocity and attitude
  still at ``t_prev``, refined through their correlations), then position, velocity and attitude
  integrated over the interval with the readings linear between the estimates at ``t_prev`` and
  ``t`` (:mod:`.integrate`). Each point of the sigma-point cloud starts the interval at its own
  ``f_b`` less the update's change of the mean: the errors at the two ends are taken as equal, as
  they are for a random walk much slower than the readings (conservative otherwise). The
  prediction keeps the propagated central point as the mean and takes the covariance about it
  (as the input formulation does, :mod:`.input`): the points' weighted mean would move the
  estimate by the nonlinearity of a wide attitude spread, which is not information (measured on
  the manoeuvring trajectory, 28 states, default priors, exact readings: 769 m off after 60 s
  with the weighted mean, 4.9 m about the centre).

Readings that are interval means (``imu_output: interval_mean``, ``second_order`` and ``rk4``): the
``f_b``, ``w_ib_b`` states are then the means over the interval that ends at their time (the
measurement model, eq. 8, unchanged: a mean reading measures the mean rate), and the interval is
integrated with the line through the previous and the new mean at their intervals' middles
(:func:`.integrate.interval_mean_bounds`): from ``m - change / 2`` to ``m + change / 2``, whose mean
over the interval is the new mean ``m``. The random walk's model is the same for a mean.

Sensor-error states and the IMU update (``sensor_errors_from_imu``). In eq. 8 the readings alone
do not determine ``s`` and ``b``: ``f_b`` and ``w_ib_b`` are free random walks, so any ``s``,
``b`` fits the readings as well as any other. Only the random-walk model's statistics (how fast
the true rates may change) tie them, and a manoeuvre that the model does not expect then moves
them: the scale factors run away under fast rotation (docs/mechanization.md, "What the
readings cannot tell"; docs/study.md, "Why the sensor errors drift in the paper's formulation").
By default the IMU update therefore treats them as *consider*
states (Schmidt): it leaves their estimates and covariance as they are and updates only their
correlations with the rest, so their uncertainty still enters every other estimate; aiding
measurements, which do observe them, update them in full. ``sensor_errors_from_imu: true`` is the
paper's filter.
"""

from __future__ import annotations

from functools import partial

import numpy as np

from ..linalg import symmetrize
from ..state import STATES_BY_IMU_ROLE
from ..ukf import SigmaPointFilter
from .common import ProcessNoise, StrapdownModel


class MeasurementModel(StrapdownModel):
    """The 16- or 28-state filter with the IMU readings as measurements (the module docstring).

    ``sensor_errors_from_imu``: whether the IMU update moves the sensor-error states (28 states).
    """

    imu_role = "measurement"
    roles_states = STATES_BY_IMU_ROLE["measurement"]

    def __init__(self, states: int = 16, attitude: str = "multiplicative", integrator: str = "second_order",
                 noise: ProcessNoise | None = None, sensor_errors_from_imu: bool = False,
                 imu_output: str = "sampled") -> None:
        super().__init__(states, attitude, integrator, noise, imu_output)
        self._sensor_errors = "sensor_errors" in self.layout
        # Without sensor errors the readings measure error components directly (H = [0 I]).
        self.measured_components = None if self._sensor_errors else self.layout.error.measured
        self.consider = (self.layout.error.sensor_errors
                         if self._sensor_errors and not sensor_errors_from_imu else None)

    def interval_readings(self, rows: np.ndarray, start: np.ndarray,
                          end: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The states' ``f_b``, ``w_ib_b`` plus ``start`` and ``end`` ``(..., 6)``: the readings'
        offsets from the state at the interval's bounds (zero for ``study``, which holds them)."""
        s = self.layout.state
        measured = rows[..., s.measured]
        at_start, at_end = measured + start, measured + end
        return at_start[..., :3], at_end[..., :3], at_start[..., 3:], at_end[..., 3:]

    def body_rates(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The states' own ``f_b``, ``w_ib_b``."""
        s = self.layout.state
        return rows[..., s.f_b], rows[..., s.w_ib_b]

    def measure(self, x: np.ndarray) -> np.ndarray:
        """Noise-free IMU readings ``[accel m/s^2, gyro rad/s]`` ``(..., 6)`` of states ``(..., n_x)``."""
        s = self.layout.state
        if not self._sensor_errors:
            return x[..., s.measured]
        return self.reading_of(x, x[..., s.f_b], x[..., s.w_ib_b])

    def correct(self, filt: SigmaPointFilter, x: np.ndarray, p: np.ndarray, y: np.ndarray,
                r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(x, P)`` updated with the readings ``y`` ``[accel, gyro]`` of covariance ``r``: the
        direct update where they measure error components (16 states), else the unscented one."""
        if self.measured_components is not None:
            x, p, _ = filt.update_direct(x, p, y - self.measure(x), self.measured_components, r)
        else:
            x, p, _ = filt.update_unscented(x, p, y, self.measure, r, consider=self.consider)
        return x, p

    def advance(self, filt: SigmaPointFilter, x: np.ndarray, p: np.ndarray, dt: float, y: np.ndarray,
                r: np.ndarray, use_reading: bool, substeps: int) -> tuple[np.ndarray, np.ndarray]:
        """``(x, P)`` at the reading's time, ``dt`` (s) after ``x``'s, in ``substeps`` equal prediction
        steps; ``use_reading`` false (a saturated reading): predict only, the rates held."""
        h = dt / substeps
        zero = np.zeros(x.shape[:-1] + (6,))
        if self.integrator == "study":
            for _ in range(substeps):
                x, p = filt.predict_errors(x, p, partial(self.propagate_errors, dt=h, start=zero, end=zero),
                                           self.process_noise(x, h))
            return self.correct(filt, x, p, y, r) if use_reading else (x, symmetrize(p))
        p = p + self.process_noise(x, dt)
        change, shift = zero, 0.0
        if use_reading:
            before = x[..., self.layout.state.measured]
            x, p = self.correct(filt, x, p, y, r)
            change = x[..., self.layout.state.measured] - before
            # Interval means: the states are the last interval's means, the interval's line through
            # them and the previous ones runs from m - change / 2 to m + change / 2.
            shift = 0.5 if self.imu_output == "interval_mean" else 0.0
        for j in range(substeps):
            start = change * ((j - substeps) / substeps + shift)
            end = change * ((j + 1 - substeps) / substeps + shift)
            x, p = filt.predict_errors(x, p, partial(self.propagate_errors, dt=h, start=start, end=end), 0.0,
                                       about_centre=True)
        return x, symmetrize(p)

