"""``process_bag``: run the estimator over the IMU and aiding topics of a bag, offline, and write the
result as a bag.

::

    process_bag INPUT --imu-topic /imu/data --params params/estimator.yaml --output OUT
                [--fix-topic T] [--gnss-velocity-topic T] [--wheel-topic T]
                [--drop TOPIC:START-END ...] [--storage sqlite3|mcap]
                [--truth-topic T [--truth-local-frame FRAME]] [--csv F] [--plots DIR] [--tum F]
                [--reorder-window S] [--start-offset S] [--playback-duration D]
                [--smooth] [--overwrite] [--quiet]

``INPUT`` is a ROS 2 bag (directory with ``metadata.yaml``, sqlite3 or mcap; or a bare ``.db3`` /
``.mcap`` file) or a ROS 1 ``.bag`` file. Each IMU message goes through the same per-message logic
as the estimator node (:mod:`sins_ukf_ros.runner`), configured from the same parameter file, and
so does each aiding message of the inputs the file's ``use_fix``, ``use_gnss_velocity``,
``use_wheel_odometry`` turn on (the runner's ``process_input``; each input kind, its flag, topic and
type declared in :mod:`sins_ukf_ros.inputs`), on the node's topics made absolute (``/fix``, ``/gnss/vel``,
``/wheel/odometry``) or the ``--*-topic`` flags', and each instance the file's ``inputs`` names on its
``<name>.topic`` made absolute (docs/inputs.md; an input that is on but whose default topic the
bag has not is reported, as a node would hear nothing on it). All of them in header-stamp order
where a message is stamped at most ``--reorder-window`` seconds (default: the parameter file's
``history_s``) before its receive time, else in the bag's receive order, as a node subscribed to
them sees them (:mod:`sins_ukf_ros.bags.ordering`; ``--reorder-window 0``: receive order
throughout); the core places each aiding message at its own header stamp (one still late from its
history, counted as replayed; early ones pending). ``--drop TOPIC:START-END`` withholds
that topic's messages received from START to END seconds after the bag's first receive time (an
outage made in a real recording). ``--start-offset S`` and ``--playback-duration D`` (named as
``ros2 bag play``'s) read only the messages received from S seconds after the bag's first receive
time, for D seconds (default: from the start, to the end); the others are not read, and the
summary's ``window:`` line counts them (:mod:`sins_ukf_ros.bags.window`). The output bag ``OUT``
(ROS 2; storage ``--storage``, default the input's, sqlite3 for a ROS 1 input) holds, at the
input's receive times:

- the input IMU and aiding topics (copied; a ROS 1 message re-encoded as ROS 2);
- what the node publishes with the same parameters: ``/odometry/filtered`` (nav_msgs/Odometry),
  and ``/odometry/ecef`` with ``publish_ecef_odometry``, ``/fix/filtered`` (sensor_msgs/NavSatFix)
  with ``publish_navsatfix``, ``/tf`` (tf2_msgs/TFMessage, ``world_frame -> base_link_frame``)
  with ``publish_tf``;
- with ``--truth-topic T``: ``T`` copied, and ``/odometry/error`` (nav_msgs/Odometry) at each
  estimate: position = estimate minus truth (world axes, m), orientation = ``q_est * conj(q_truth)``
  (the rotation error about the world axes), twist = estimate minus truth (body axes), NaN where
  the truth does not give them, covariances those of the estimate, so the error and its own sigma
  travel together. ``T`` may be sensor_msgs/NavSatFix (geodetic), nav_msgs/Odometry in the
  ``earth_frame`` (ECEF) or in the estimator's ``world_frame``, or nav_msgs/Odometry in the frame
  ``--truth-local-frame`` names (a local z-up frame such as a motion-capture ``vicon``: its origin
  is put on the estimate's first compared position, position only); any other frame is refused
  (:mod:`sins_ukf_ros.bags.truth`). Truth is interpolated linearly (orientation: nlerp) to the
  estimate's stamp; stamps outside the truth's span, or in a truth gap longer than
  ``--truth-max-gap`` seconds, get no error message.

``--tum F`` writes the estimate as a TUM trajectory to ``F`` and the compared truth to ``F``'s
stem with ``_truth`` (``run.tum``, ``run_truth.tum``): ``timestamp tx ty tz qx qy qz qw``, for
evo (``evo_ape tum run_truth.tum run.tum``).

``--smooth`` also runs the forward-backward smoother (docs/smoother.md): ``/odometry/smoothed``
beside ``/odometry/filtered``, with ``--tum F`` the smoothed trajectory in ``F``'s stem with
``_smoothed``, with ``--plots`` both; the input formulation only (``imu_role: input``).

The run is deterministic (same bag, same parameters: byte-identical messages). Every output (bag,
CSV, plots) is written to a temporary sibling and renamed into place only when the whole run
succeeds. Exit codes: 0 success, 1 a bad input or option (one line on stderr, ``process_bag:
error: ...``), 130 interrupted (SIGINT), 143 terminated (SIGTERM); neither leaves output.

This module is the command line; the work is :func:`sins_ukf_ros.bags.process.process`.
"""

from __future__ import annotations

import time

STARTED = time.perf_counter()
"""The command's start, before its imports: the summary's start-up counts them."""

import argparse  # noqa: E402
import gc  # noqa: E402
import sys  # noqa: E402
from collections.abc import Sequence  # noqa: E402

from sins_ukf_core.parameters import ConfigError  # noqa: E402
from sins_ukf_ros import inputs  # noqa: E402
from sins_ukf_ros.bags.cli import OneLineParser, reporting_failure  # noqa: E402
from sins_ukf_ros.bags.io import STORAGES, BagError  # noqa: E402
from sins_ukf_ros.bags.process import PROG, process  # noqa: E402
from sins_ukf_ros.bags.window import (  # noqa: E402
    MAX_SECONDS,
    add_window_arguments,
    seconds,
    window_from_arguments,
)


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog=PROG,
        description="Run the sins_ukf estimator over the IMU and aiding topics of a ROS 1 or ROS 2 bag and "
                    "write a ROS 2 bag with the inputs, what the node publishes and (with --truth-topic) "
                    "the truth and /odometry/error.")
    parser.add_argument("input", help="ROS 2 bag (directory, .db3 or .mcap) or ROS 1 .bag file")
    parser.add_argument("--imu-topic", default="/imu/data", help="sensor_msgs/Imu topic (default /imu/data)")
    parser.add_argument("--params", required=True,
                        help="the estimator node's parameter file (e.g. params/estimator.yaml)")
    parser.add_argument("--output", "-o", required=True, help="output ROS 2 bag directory (must not exist)")
    parser.add_argument("--storage", choices=STORAGES,
                        help="output storage (default: the input's; sqlite3 for a ROS 1 input)")
    for kind in inputs.kinds().values():
        if kind.flag is not None:
            parser.add_argument(kind.flag, dest=f"topic_of_{kind.name}", metavar="TOPIC",
                                help=f"{kind.msgtype.replace('/msg/', '/')} topic of {kind.name}, with "
                                     f"{kind.enable_parameter} (default /{kind.topic})")
    parser.add_argument("--drop", action="append", default=[], type=_drop, metavar="TOPIC:START-END",
                        help="withhold TOPIC's messages received START to END s after the bag's start "
                             "(repeatable)")
    parser.add_argument("--truth-topic", help="ground truth: sensor_msgs/NavSatFix, or nav_msgs/Odometry in "
                        "earth_frame (ECEF), in world_frame, or in --truth-local-frame")
    parser.add_argument("--truth-local-frame", metavar="FRAME",
                        help="an Odometry truth in FRAME (local, z up, e.g. vicon) is compared after its "
                             "origin is put on the estimate's first compared position (position only)")
    parser.add_argument("--truth-max-gap", type=float, default=0.5, metavar="S",
                        help="no error across truth gaps longer than this, s (default 0.5)")
    parser.add_argument("--reorder-window", type=float, metavar="S",
                        help="take messages stamped up to S s before their receipt in stamp order "
                             "(default: the parameter file's history_s; 0: receive order, as a node)")
    add_window_arguments(parser)
    parser.add_argument("--csv", help="also write one CSV row per IMU message here")
    parser.add_argument("--plots", help="also write PNG plots into this directory")
    parser.add_argument("--tum", help="also write the estimate as a TUM trajectory here, the truth beside it "
                        "(stem + _truth)")
    parser.add_argument("--smooth", action="store_true",
                        help="also run the forward-backward smoother: /odometry/smoothed, with --tum a "
                             "FILE_smoothed trajectory, with --plots both (docs/smoother.md)")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing output bag")
    parser.add_argument("--quiet", "-q", action="store_true", help="no progress bar, no summary")
    return parser


def _drop(text: str) -> tuple[str, float, float]:
    """``TOPIC:START-END`` (seconds) as a ``--drop`` window."""
    topic, _, window = text.rpartition(":")
    start, _, end = window.partition("-")
    try:
        values = float(start), float(end)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected TOPIC:START-END in seconds, e.g. "
                                         f"/fix:20-40") from None
    if not topic:
        raise argparse.ArgumentTypeError(f"{text!r}: no topic (expected TOPIC:START-END)")
    return topic, *values


def main(argv: Sequence[str] | None = None) -> int:
    """Console entry point; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    # The modules, the typestore and the parameters live as long as the run; frozen, the garbage
    # collector's full collections no longer walk them, which cost a third of the run time.
    gc.freeze()
    with reporting_failure(PROG, (BagError, ConfigError), one_line=False) as failure:
        if not seconds(args.truth_max_gap, positive=True):
            raise BagError(f"--truth-max-gap: {args.truth_max_gap!r} must be a positive number of seconds "
                           f"(at most {MAX_SECONDS:g})")
        topics = {kind: topic for kind in inputs.kinds()
                  if (topic := getattr(args, f"topic_of_{kind}", None))}
        summary = process(args.input, args.imu_topic, args.params, args.output, args.storage,
                          args.truth_topic, args.csv, args.plots, args.overwrite, args.quiet,
                          args.truth_max_gap, topics=topics, drops=args.drop, tum=args.tum,
                          truth_local_frame=args.truth_local_frame, reorder_window_s=args.reorder_window,
                          command_started=STARTED, smooth=args.smooth, window=window_from_arguments(args))
    if failure.exit_code:
        return failure.exit_code
    if not args.quiet:
        sys.stdout.write(summary.text())
        if summary.messages and summary.published == 0:
            sys.stdout.write("warning: no odometry was published (see 'answered' and 'rejected')\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
