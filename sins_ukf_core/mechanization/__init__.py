"""The strapdown mechanizations: how the IMU readings drive the filter.

- :mod:`.measurement`: the paper's formulation, the readings as measurements of ``f_b``,
  ``w_ib_b`` states (16 and 28 states);
- :mod:`.input`: the production formulation, the readings as the input of the strapdown
  integration and an error-state filter over it (15 and 21 states);
- :mod:`.integrate`: the interval integration both use (``study``, ``second_order``, ``rk4``);
- :mod:`.common`: the manifold, error-coordinate maps, process noise and sigma-cloud propagation
  they share.
"""

from __future__ import annotations

from ..calibration import Calibration
from ..state import IMU_ROLES, STATES_BY_IMU_ROLE
from .common import QUATERNION_NORM_VARIANCE, ProcessNoise, StrapdownModel
from .input import InputModel
from .integrate import IMU_OUTPUTS
from .integrate import SCHEMES as INTEGRATORS
from .measurement import MeasurementModel

__all__ = ["IMU_OUTPUTS", "IMU_ROLES", "INTEGRATORS", "QUATERNION_NORM_VARIANCE", "STATES_BY_IMU_ROLE",
           "InputModel", "MeasurementModel", "ProcessNoise", "StrapdownModel", "make_model"]


def make_model(imu_role: str, states: int, attitude: str = "multiplicative", integrator: str = "second_order",
               noise: ProcessNoise | None = None, sensor_errors_from_imu: bool = False,
               imu_output: str = "sampled", calibration: tuple[Calibration, ...] = ()) -> StrapdownModel:
    """The model of a formulation (``imu_role``, one of ``IMU_ROLES``) with ``states`` states, of
    readings that are ``imu_output`` (one of ``IMU_OUTPUTS``), with the ``calibration`` states
    (:mod:`sins_ukf_core.calibration`; the input role's only)."""
    if imu_role == "measurement":
        if calibration:
            raise ValueError("calibration states: imu_role input only")
        return MeasurementModel(states, attitude, integrator, noise, sensor_errors_from_imu, imu_output)
    if imu_role == "input":
        return InputModel(states, attitude, integrator, noise, imu_output, calibration)
    raise ValueError(f"imu_role must be one of {IMU_ROLES}, got {imu_role!r}")
