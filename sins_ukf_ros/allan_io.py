"""The still recordings ``sins-ukf-allan`` reads: a bag's IMU topic or a CSV file, as reading times
(s) and the two triads' readings, cut to a window.

CSV: a header line naming the columns, comma-separated, then one reading per line; the columns
:data:`CSV_COLUMNS` must be there (in any order; others are ignored): ``t_s`` the reading's time
(s, any origin), ``accel_{x,y,z}_m_s2`` the specific force (m/s^2) and ``gyro_{x,y,z}_rad_s`` the
angular rate (rad/s), IMU axes. A bag: sensor_msgs/Imu on the topic, times from the header stamps
(the sensor's, not the receive times a recorder adds its delays to), read through
:class:`sins_ukf_ros.bags.source.BagImuSource` (ROS 1 or ROS 2, sqlite3 or mcap).

The window ``--from S --to S`` is in seconds since the first reading's time.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sins_ukf_ros.bags.io import atomic_write_bytes
from sins_ukf_ros.bags.source import BagImuSource

CSV_COLUMNS = ("t_s", "accel_x_m_s2", "accel_y_m_s2", "accel_z_m_s2", "gyro_x_rad_s", "gyro_y_rad_s",
               "gyro_z_rad_s")


class RecordingError(Exception):
    """A recording cannot be used; the message is one line naming the file and the problem."""


@dataclass(frozen=True)
class Recording:
    """Reading times ``t_s`` (N,) s, ``accel_b`` (N, 3) m/s^2, ``gyro_b`` (N, 3) rad/s."""

    t_s: np.ndarray
    accel_b: np.ndarray
    gyro_b: np.ndarray

    def window(self, from_s: float | None, to_s: float | None) -> Recording:
        """The readings from ``from_s`` to ``to_s`` seconds after the first (either end open)."""
        since = self.t_s - self.t_s[0] if len(self.t_s) else self.t_s
        keep = np.ones(len(since), dtype=bool)
        if from_s is not None:
            keep &= since >= from_s
        if to_s is not None:
            keep &= since <= to_s
        return Recording(self.t_s[keep], self.accel_b[keep], self.gyro_b[keep])


def read_csv(path: str | Path) -> Recording:
    """A :class:`Recording` from a CSV file (module docstring); :class:`RecordingError` otherwise."""
    path = Path(path)
    try:
        with open(path, encoding="utf-8") as stream:
            header = [name.strip() for name in stream.readline().split(",")]
            missing = [c for c in CSV_COLUMNS if c not in header]
            if missing:
                raise RecordingError(f"{path}: the header lacks column(s) {', '.join(missing)} (wanted "
                                     f"{','.join(CSV_COLUMNS)})")
            data = np.loadtxt(stream, delimiter=",", ndmin=2, usecols=[header.index(c) for c in CSV_COLUMNS])
    except ValueError as error:
        raise RecordingError(f"{path}: not numbers where readings should be ({error})") from None
    except UnicodeDecodeError:
        raise RecordingError(f"{path}: not a text (CSV) file") from None
    return Recording(data[:, 0], data[:, 1:4], data[:, 4:7])


def read_bag(path: str | Path, topic: str) -> Recording:
    """A :class:`Recording` from a bag's sensor_msgs/Imu ``topic`` (header stamps); a
    :class:`~sins_ukf_ros.bags.io.BagError` names a missing topic or a corrupt bag."""
    source = BagImuSource(path, topic)
    t, accel, gyro = [], [], []
    for item in source.items():
        t.append(item.stamp_ns)
        accel.append(item.accel_b)
        gyro.append(item.gyro_b)
    stamps = np.array(t, dtype=np.int64)
    # Relative to the first stamp in integer ns, then seconds: an epoch stamp in float64 keeps only
    # about 0.2 us, which a 1 kHz IMU's intervals would feel.
    since = (stamps - stamps[0]) * 1e-9 if len(stamps) else np.zeros(0)
    return Recording(since, np.array(accel).reshape(-1, 3), np.array(gyro).reshape(-1, 3))


def write_csv(path: str | Path, recording: Recording) -> None:
    """``recording`` as a CSV file of :data:`CSV_COLUMNS` (written whole, then renamed into place)."""
    table = np.column_stack([recording.t_s, recording.accel_b, recording.gyro_b])
    lines = [",".join(CSV_COLUMNS)] + [",".join(f"{v:.9g}" for v in row) for row in table]
    atomic_write_bytes(Path(path), ("\n".join(lines) + "\n").encode())
