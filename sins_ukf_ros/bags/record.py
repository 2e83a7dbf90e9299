"""``record()``: the replay node's simulated ADIS16354 stream, its truth and (with the replay
options ``publish_fix``, ``publish_gnss_velocity``, ``publish_wheel_odometry``) its simulated aiding
messages, straight into a ROS 2 bag (what the bag holds: :mod:`sins_ukf_ros.record_sim`, the
command). The aiding messages go on the node topics made absolute (``/fix``, ``/gnss/vel``,
``/wheel/odometry``), among the IMU messages by stamp, received at their stamps.

No ROS graph: the data come from the replay node's own source
(:func:`sins_ukf_ros.replay_core.simulated_source`, configured from the replay node's parameter
file by :func:`~sins_ukf_ros.params.load_replay_file`) and are converted with the same
functions the node publishes with (:func:`conversions.fill_imu`, :func:`conversions.fill_odometry`),
so the bag holds what the node would publish. One message object of each type is filled again for
every message rather than built anew: the bag gets its serialized bytes, not the object.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from rosbags.convert.converter import default_message

from sins_ukf_core.sim.imu_profile import ImuProfile
from sins_ukf_ros import conversions as cv
from sins_ukf_ros import inputs
from sins_ukf_ros.bags.io import IMU_TYPE, ODOMETRY_TYPE, OutputBag, jazzy_typestore
from sins_ukf_ros.params import load_replay_file
from sins_ukf_ros.replay_core import AidingItem, fill_aiding, parse_trajectory, simulated_source

DEFAULT_START_STAMP_S = 1_700_000_000.0
"""Stamp of simulated time 0 when the parameter file's ``start_stamp_s`` is 0 (= "the ROS clock",
which a bag has not): fixed, so the bag is the same on every run."""


def record(output: str | Path, params: str | Path | None = None, storage: str = "sqlite3",
           overrides: Mapping[str, Any] | None = None, imu_topic: str = "/imu/data",
           truth_topic: str = "/ground_truth/odometry", overwrite: bool = False) -> dict[str, Any]:
    """Write the bag; returns a summary (counts, rate, duration, start point, stamps)."""
    options, trajectory_values = load_replay_file(params)
    p = options.replace(**{k: v for k, v in (overrides or {}).items() if v is not None})
    trajectory = parse_trajectory(trajectory_values)
    profile = ImuProfile.from_yaml(p.imu_profile_file) if p.imu_profile_file else ImuProfile()
    source = simulated_source(trajectory, profile, p.mode, p.seed, p.run, p.output_rate_hz or None,
                              p.duration_s or None, p.publish_covariance, aiding=p)
    start_ns = round((p.start_stamp_s or DEFAULT_START_STAMP_S) * 1e9)
    ts = jazzy_typestore()
    imu_msg = default_message(ts, IMU_TYPE)
    truth_msg = default_message(ts, ODOMETRY_TYPE)
    counts = {imu_topic: 0, truth_topic: 0}
    kinds = inputs.kinds()
    aiding_msgs = {name: default_message(ts, k.msgtype) for name, k in kinds.items() if k.fill is not None}
    with OutputBag(output, storage, overwrite) as out:
        c_imu = out.add_topic(imu_topic, IMU_TYPE)
        c_truth = out.add_topic(truth_topic, ODOMETRY_TYPE) if p.publish_truth else None
        c_aiding: dict[str, Any] = {}
        for item in source.items(p.truth_divider):
            stamp_ns = getattr(item, "stamp_ns", None)  # a simulated item has none: from its data time
            stamp_ns = stamp_ns if stamp_ns is not None else start_ns + round(item.t_s * 1e9)
            sec, nanosec = cv.nanoseconds_to_stamp(stamp_ns)
            if isinstance(item, AidingItem):
                topic = "/" + kinds[item.kind].topic
                if topic not in c_aiding:
                    c_aiding[topic] = out.add_topic(topic, kinds[item.kind].msgtype)
                    counts[topic] = 0
                msg = fill_aiding(aiding_msgs[item.kind], item, sec, nanosec, p)
                out.write(c_aiding[topic], stamp_ns, msg)
                counts[topic] += 1
                continue
            cv.fill_imu(imu_msg, item.accel_b, item.gyro_b, sec, nanosec, item.frame_id or p.frame_id,
                        item.accel_covariance, item.gyro_covariance)
            out.write(c_imu, stamp_ns, imu_msg)
            counts[imu_topic] += 1
            if item.truth is not None and c_truth is not None:
                cv.fill_odometry(truth_msg, item.truth, sec, nanosec, p.world_frame, p.base_link_frame)
                out.write(c_truth, stamp_ns, truth_msg)
                counts[truth_topic] += 1
        out.commit()
    data = source.data
    return {"counts": counts, "rate_hz": data.output_rate_hz, "mode": data.mode,
            "duration_s": float(data.t[-1] - data.t[0]) if len(data.t) else 0.0,
            "origin_lla_deg": source.origin_lla_deg, "start_stamp_ns": start_ns,
            "trajectory": trajectory["type"], "seed": p.seed}
