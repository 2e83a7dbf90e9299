"""A bag as the replay node's data source: the IMU topic of a ROS 1 or ROS 2 bag, with its timing.

:class:`BagImuSource` opens and checks the bag up front (a one-line
:class:`~sins_ukf_ros.bags.io.BagError` naming the problem, before anything is published) and
:meth:`BagImuSource.items` yields :class:`BagReplayItem` (a :class:`~sins_ukf_ros.replay_core.ReplayItem`,
so the replay node's publishing loop takes them as they are) in recorded order:

- ``stamp_ns`` and ``frame_id``: the recorded header stamp and frame, untouched;
- ``accel_b``, ``gyro_b`` and both covariances as recorded (the orientation is not carried: the
  estimator ignores it, and the node publishes it as absent);
- ``t_s``: the recorded receive time relative to the first message, so the node's pacer
  (``rate_factor``) reproduces the recorded inter-message timing, scaled.

Looping (``loop=True``): the passes repeat for ever. Each pass publishes the recorded stamps again,
so they jump back; the estimator would refuse them as stale, so the first item of every pass after
the first has ``reset_before`` set and the replay node calls the estimator's ``reset`` service
(std_srvs/Trigger) and waits for its answer before publishing it: every pass is a clean run from
the same start, exactly like the first. The pacing time ``t_s`` keeps increasing across passes (one
median message period between the end of a pass and the start of the next).

Nothing here imports rclpy.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sins_ukf_ros import conversions as cv
from sins_ukf_ros.bags.io import IMU_TYPE, InputBag
from sins_ukf_ros.replay_core import ReplayItem


@dataclass
class BagReplayItem(ReplayItem):
    """A :class:`ReplayItem` from a bag: pass number ``loop``, ``index`` within the pass, and
    ``reset_before``: reset the estimator before publishing this one (first item of a later pass)."""

    loop: int = 0
    index: int = 0
    reset_before: bool = False


def _covariance(values: Any) -> np.ndarray:
    return np.array(values, dtype=np.float64).reshape(9)


class BagImuSource:
    """The ``topic`` (sensor_msgs/Imu) of the bag at ``path`` as replay items."""

    def __init__(self, path: str | Path, topic: str = "/imu/data") -> None:
        self.path = Path(path)
        with InputBag(self.path) as bag:  # check now: fail before publishing anything
            info = bag.topic(topic, (IMU_TYPE,))
            self.topic = info.name
            self.count = info.count
            self.format = bag.format
            self.duration_s = (bag.end_ns - bag.start_ns) * 1e-9
        self._period_s: float | None = None

    def __len__(self) -> int:
        return self.count

    def items(self, loop: bool = False) -> Iterator[BagReplayItem]:
        """Items in recorded order, pass after pass if ``loop``; raises :class:`BagError` if the bag
        turns out corrupt while reading (what was yielded before stays valid)."""
        n = 0
        pass_start_s = 0.0
        while True:
            last_s, yielded = 0.0, 0
            receive_ns: list[int] = []
            with InputBag(self.path) as bag:
                info = bag.topic(self.topic, (IMU_TYPE,))
                first_ns: int | None = None
                for conn, t_ns, raw in bag.raw_messages([info]):
                    if first_ns is None:
                        first_ns = t_ns
                    msg = bag.decode(conn, raw, t_ns)
                    last_s = (t_ns - first_ns) * 1e-9
                    if len(receive_ns) < 1000:
                        receive_ns.append(t_ns)
                    yield BagReplayItem(
                        t_s=pass_start_s + last_s,
                        accel_b=np.array([msg.linear_acceleration.x, msg.linear_acceleration.y,
                                          msg.linear_acceleration.z], dtype=float),
                        gyro_b=np.array([msg.angular_velocity.x, msg.angular_velocity.y,
                                         msg.angular_velocity.z], dtype=float),
                        accel_covariance=_covariance(msg.linear_acceleration_covariance),
                        gyro_covariance=_covariance(msg.angular_velocity_covariance),
                        frame_id=str(msg.header.frame_id),
                        stamp_ns=cv.stamp_to_nanoseconds(msg.header.stamp),
                        loop=n, index=yielded, reset_before=n > 0 and yielded == 0)
                    yielded += 1
            if not loop or yielded == 0:
                return
            if self._period_s is None:
                gaps = np.diff(np.array(receive_ns, dtype=np.int64)) * 1e-9
                self._period_s = float(np.median(gaps)) if len(gaps) else 0.01
            pass_start_s += last_s + self._period_s
            n += 1
