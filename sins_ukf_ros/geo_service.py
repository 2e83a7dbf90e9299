"""``fromLL`` and ``toLL``: robot_localization's conversion services (``robot_localization/srv/FromLL``,
``ToLL``), answered by the estimator node in its world frame (``map``: ENU at the datum,
:mod:`.map_frame`), so that Nav2's GPS waypoint follower, which converts each waypoint through
``/fromLL``, works unchanged.

Offered when robot_localization's services can be imported (``ros-jazzy-robot-localization``,
which brings geographic_msgs); else one log line says why not. The names are navsat_transform's
(relative: ``/fromLL`` and ``/toLL`` in the root namespace, where Nav2 looks).

``fromLL``: GeoPoint (latitude, longitude deg, altitude m: the ellipsoidal height the filter uses,
as NavSatFix gives it) to the map point (m, ENU at the datum); ``toLL`` the inverse. Before the
datum is known (``datum: first_fix``, no fix yet) there is no map: the answer is NaN in every field,
counted (``unanswered``) and logged, so that a caller sees it cannot use it rather than a wrong
point.
"""

from __future__ import annotations

import math
import threading
from typing import Any

from . import map_frame

SERVICE_NAMES = ("fromLL", "toLL")


def service_types() -> tuple[type, type] | None:
    """``(FromLL, ToLL)`` of robot_localization, or None where they cannot be imported."""
    try:
        from robot_localization.srv import FromLL, ToLL
    except ImportError:
        return None
    return FromLL, ToLL


class GeoServices:
    """The two services on ``node`` for ``runner`` (its estimator's datum), under ``lock`` (the
    runner's: a reset or the first fix moves the datum)."""

    def __init__(self, node: Any, runner: Any, lock: threading.Lock) -> None:
        self._node, self._runner, self._lock = node, runner, lock
        self.answered = 0
        self.unanswered = 0
        types = service_types()
        self.services = []
        if types is None:
            node.get_logger().info("fromLL/toLL not offered: robot_localization's services cannot be "
                                   "imported (on a ROS 2 system: apt install ros-jazzy-robot-localization)")
            return
        from_ll, to_ll = types
        self.services = [node.create_service(from_ll, "fromLL", self._from_ll),
                         node.create_service(to_ll, "toLL", self._to_ll)]

    def _datum(self) -> tuple[Any, Any] | None:
        if not self._runner.origin_known:
            self.unanswered += 1
            self._node.get_logger().warning(f"fromLL/toLL: no map yet ({self._runner.world_origin()}): "
                                            "answered with NaN")
            return None
        self.answered += 1
        world = self._runner.estimator.world  # frozen: a datum taken later makes another
        return world.origin_r_e, world.c_en

    def _from_ll(self, request: Any, response: Any) -> Any:
        with self._lock:
            datum = self._datum()
        ll = request.ll_point
        if datum is None:
            p_n = (math.nan,) * 3
        else:
            p_n = map_frame.enu_from_geodetic(*datum, ll.latitude, ll.longitude, ll.altitude)
        response.map_point.x, response.map_point.y, response.map_point.z = (float(v) for v in p_n)
        return response

    def _to_ll(self, request: Any, response: Any) -> Any:
        with self._lock:
            datum = self._datum()
        p = request.map_point
        lla = (math.nan,) * 3 if datum is None else map_frame.geodetic_from_enu(*datum, [p.x, p.y, p.z])
        response.ll_point.latitude, response.ll_point.longitude, response.ll_point.altitude = lla
        return response

    @property
    def status(self) -> str:
        """One line for the diagnostics."""
        if not self.services:
            return "not offered: robot_localization's services cannot be imported"
        return f"{self.answered} answered, {self.unanswered} before the datum was known (NaN)"
