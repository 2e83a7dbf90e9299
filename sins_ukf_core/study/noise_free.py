"""The integration error alone: the strapdown integration driven by exact readings (E4's order of
accuracy).

With noise the study's errors are those of the noise (E4's Monte Carlo RMSE does not depend on
``dt``), so the order of an integrator shows only without it: here each scheme of
:mod:`sins_ukf_core.mechanization.integrate` (the reference the filters' fast paths are checked
against) integrates position, velocity and attitude from the true start, with the readings the
trajectory's exact ``f_b``, ``w_ib_b`` at the sample instants (what the simulator's ``perfect``
mode gives on the direct path). No filter is involved: unaided, the input formulation's mean is
exactly this integration, and the measurement formulation's would add its random-walk lag.
A first-order scheme's end error halves when ``dt`` halves, a second-order one's quarters.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..mechanization import integrate
from ..sim.trajectories import Trajectory

__all__ = ["integration_errors_m"]


def integration_errors_m(trajectories: Sequence[Trajectory], scheme: str, dt_s: float,
                         duration_s: float) -> np.ndarray:
    """End position error (m, 3-D norm, ECEF) of ``scheme`` over ``duration_s`` at steps of
    ``dt_s`` (s), one per trajectory, ``(len(trajectories),)``.

    The trajectories are integrated side by side (a leading axis), so several cost what one does.
    The readings at both ends of each interval are passed; ``study`` uses only the start's (it
    holds the previous reading, as the paper's filter does).
    """
    steps = round(duration_s / dt_s)
    t = np.arange(steps + 1) * dt_s
    truths = [trajectory.truth(t) for trajectory in trajectories]
    f_b = np.stack([truth.f_b for truth in truths], axis=1)
    w_ib_b = np.stack([truth.w_ib_b for truth in truths], axis=1)
    r_e = np.stack([truth.r_e[0] for truth in truths])
    v_e = np.stack([truth.v_e[0] for truth in truths])
    q_eb = np.stack([truth.q_eb[0] for truth in truths])
    for k in range(steps):
        r_e, v_e, q_eb = integrate.integrate(scheme, r_e, v_e, q_eb, f_b[k], f_b[k + 1], w_ib_b[k],
                                             w_ib_b[k + 1], dt_s)
    end = np.stack([truth.r_e[-1] for truth in truths])
    return np.linalg.norm(end - r_e, axis=-1)
