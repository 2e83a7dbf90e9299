"""``record_sim``: write the replay node's simulated ADIS16354 stream and its truth straight into a bag.

::

    record_sim OUTPUT [--params params/replay.yaml] [--storage sqlite3|mcap] [--duration S]
               [--mode perfect|ideal|real] [--seed N] [--output-rate HZ] [--start-stamp S]
               [--imu-topic /imu/data] [--truth-topic /ground_truth/odometry] [--overwrite] [--quiet]

No ROS graph: the data come from the replay node's own source
(:func:`sins_ukf_ros.replay_core.simulated_source`, configured by the replay node's parameters,
:data:`sins_ukf_ros.replay_core.REPLAY_PARAMETERS` and ``trajectory.*``) and are converted with the
same functions the node publishes with (:func:`conversions.fill_imu`, :func:`conversions.fill_odometry`),
so the bag holds what ``ros2 run sins_ukf_ros replay`` would publish:

- ``/imu/data`` (sensor_msgs/Imu, frame ``frame_id``, covariances from the simulator's noise);
- ``/ground_truth/odometry`` (nav_msgs/Odometry, ``world_frame`` = ENU at the trajectory's start,
  child ``base_link_frame``) with every ``truth_divider``-th message.

Stamps are ``start stamp + simulated time`` (``--start-stamp``, default the parameter file's
``start_stamp_s`` or, when that is 0 = "the ROS clock", a fixed 1700000000.0 s so the bag is the same
on every run); the bag's receive times equal the stamps. Deterministic for a given seed. The bag is
written to a temporary sibling and renamed when complete. Exit codes: 0, 1 bad input, 130 interrupted.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from rosbags.convert.converter import default_message

from sins_ukf_core.config import ConfigError, load_parameter_mapping
from sins_ukf_core.imu_sim import ImuProfile
from sins_ukf_ros import conversions as cv
from sins_ukf_ros.bag_io import IMU_TYPE, ODOMETRY_TYPE, STORAGES, BagError, OutputBag, jazzy_typestore
from sins_ukf_ros.process_bag import OneLineParser
from sins_ukf_ros.replay_core import (
    REPLAY_PARAMETERS,
    TRAJECTORY_KEYS,
    check_replay_parameters,
    parse_trajectory,
    simulated_source,
)

PROG = "record_sim"
DEFAULT_START_STAMP_S = 1_700_000_000.0


def replay_parameters(path: str | Path | None, section: str = "replay") -> dict[str, Any]:
    """The replay node's parameters from its parameter file (defaults for what it omits).

    ``trajectory.*`` may be written nested (``trajectory: {type: ...}``) or dotted. Unknown keys
    are an error naming them. Returns the flat mapping (``trajectory.<key>`` keys included)."""
    values: dict[str, Any] = {name: default for name, (default, _) in REPLAY_PARAMETERS.items()}
    values["trajectory.type"] = "uniform_acceleration"
    if path is None:
        return values
    try:
        data = load_parameter_mapping(path, section)
    except ConfigError as error:
        if "no node" not in str(error):
            raise
        data = load_parameter_mapping(path, None)
    flat: dict[str, Any] = {}
    for key, value in data.items():
        if key == "trajectory" and isinstance(value, Mapping):
            flat.update({f"trajectory.{k}": v for k, v in value.items()})
        else:
            flat[key] = value
    known = set(values) | {f"trajectory.{k}" for k in TRAJECTORY_KEYS}
    unknown = sorted(set(flat) - known - {"use_sim_time"})
    if unknown:
        raise ConfigError(f"{path}: unknown replay parameter(s): {', '.join(unknown)}")
    values.update(flat)
    return values


def record(output: str | Path, params: str | Path | None = None, storage: str = "sqlite3",
           overrides: Mapping[str, Any] | None = None, imu_topic: str = "/imu/data",
           truth_topic: str = "/ground_truth/odometry", overwrite: bool = False) -> dict[str, Any]:
    """Write the bag; returns a summary (counts, rate, duration, start point, stamps)."""
    p = replay_parameters(params)
    p.update({k: v for k, v in (overrides or {}).items() if v is not None})
    trajectory = parse_trajectory({k.split(".", 1)[1]: v for k, v in p.items()
                                   if k.startswith("trajectory.")})
    check_replay_parameters(p)
    profile = ImuProfile.from_yaml(p["imu_profile_file"]) if p["imu_profile_file"] else ImuProfile()
    source = simulated_source(trajectory, profile, p["mode"], int(p["seed"]), int(p["run"]),
                              float(p["output_rate_hz"]) or None, float(p["duration_s"]) or None,
                              bool(p["publish_covariance"]))
    start_ns = round((float(p["start_stamp_s"]) or DEFAULT_START_STAMP_S) * 1e9)
    ts = jazzy_typestore()
    imu_msg = default_message(ts, IMU_TYPE)
    truth_msg = default_message(ts, ODOMETRY_TYPE)
    counts = {imu_topic: 0, truth_topic: 0}
    with OutputBag(output, storage, overwrite) as out:
        c_imu = out.add_topic(imu_topic, IMU_TYPE)
        c_truth = out.add_topic(truth_topic, ODOMETRY_TYPE) if p["publish_truth"] else None
        for item in source.items(int(p["truth_divider"])):
            stamp_ns = item.stamp_ns if item.stamp_ns is not None else start_ns + round(item.t_s * 1e9)
            sec, nanosec = cv.nanoseconds_to_stamp(stamp_ns)
            cv.fill_imu(imu_msg, item.accel_b, item.gyro_b, sec, nanosec, item.frame_id or p["frame_id"],
                        item.accel_covariance, item.gyro_covariance)
            out.write(c_imu, stamp_ns, imu_msg)
            counts[imu_topic] += 1
            if item.truth is not None and c_truth is not None:
                cv.fill_odometry(truth_msg, item.truth, sec, nanosec, p["world_frame"], p["base_link_frame"])
                out.write(c_truth, stamp_ns, truth_msg)
                counts[truth_topic] += 1
        out.commit()
    data = source.data
    return {"counts": counts, "rate_hz": data.output_rate_hz, "mode": data.mode,
            "duration_s": float(data.t[-1] - data.t[0]) if len(data.t) else 0.0,
            "origin_lla_deg": source.origin_lla_deg, "start_stamp_ns": start_ns,
            "trajectory": trajectory["type"], "seed": int(p["seed"])}


def build_parser() -> OneLineParser:
    parser = OneLineParser(
        prog=PROG, description="Write the replay node's simulated ADIS16354 IMU stream and ground truth into "
                               "a ROS 2 bag, without a ROS graph.")
    parser.add_argument("output", help="output ROS 2 bag directory (must not exist)")
    parser.add_argument("--params", help="the replay node's parameter file (replay: ros__parameters: ...)")
    parser.add_argument("--storage", choices=STORAGES, default="sqlite3", help="default sqlite3")
    parser.add_argument("--duration", type=float, metavar="S",
                        help="seconds of data (default: the trajectory's)")
    parser.add_argument("--mode", choices=("perfect", "ideal", "real"), help="sensor model (default real)")
    parser.add_argument("--seed", type=int, help="random seed (default 1)")
    parser.add_argument("--output-rate", type=float, metavar="HZ",
                        help="IMU rate; default the device path, 819.2 Hz")
    parser.add_argument("--start-stamp", type=float, metavar="S",
                        help=f"stamp of simulated time 0, s (default {DEFAULT_START_STAMP_S:.1f})")
    parser.add_argument("--imu-topic", default="/imu/data")
    parser.add_argument("--truth-topic", default="/ground_truth/odometry")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing output bag")
    parser.add_argument("--quiet", "-q", action="store_true", help="print nothing on success")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Console entry point; returns the exit code."""
    args = build_parser().parse_args(argv)
    overrides = {"duration_s": args.duration, "mode": args.mode, "seed": args.seed,
                 "output_rate_hz": args.output_rate, "start_stamp_s": args.start_stamp}
    started = time.perf_counter()
    try:
        if args.start_stamp is not None and not args.start_stamp > 0:
            raise ValueError(f"--start-stamp: {args.start_stamp!r} must be > 0 (a zero stamp is refused)")
        summary = record(args.output, args.params, args.storage, overrides, args.imu_topic, args.truth_topic,
                         args.overwrite)
    except (BagError, ConfigError, ValueError, TypeError) as error:
        print(f"{PROG}: error: {' '.join(str(error).split())}", file=sys.stderr)
        return 1
    except OSError as error:
        print(f"{PROG}: error: {error.filename or ''}: {error.strerror or error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted; no output written", file=sys.stderr)
        return 130
    if not args.quiet:
        lat, lon, h = summary["origin_lla_deg"]
        counts = ", ".join(f"{topic} {n}" for topic, n in summary["counts"].items())
        print(f"wrote {args.output} ({args.storage}): {counts} messages")
        print(f"simulated ADIS16354, {summary['mode']} mode, seed {summary['seed']}, "
              f"{summary['rate_hz']:g} Hz, "
              f"{summary['duration_s']:.3f} s of {summary['trajectory']} from {lat} deg, {lon} deg, {h} m; "
              f"first stamp {summary['start_stamp_ns'] * 1e-9:.3f} s; {time.perf_counter() - started:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
