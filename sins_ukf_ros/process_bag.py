"""``process_bag``: run the estimator over the IMU topic of a bag, offline, and write the result as a bag.

::

    process_bag INPUT --imu-topic /imu/data --params params/estimator.yaml --output OUT
                [--storage sqlite3|mcap] [--truth-topic T] [--csv F] [--plots DIR]
                [--overwrite] [--quiet]

``INPUT`` is a ROS 2 bag (directory with ``metadata.yaml``, sqlite3 or mcap; or a bare ``.db3`` /
``.mcap`` file) or a ROS 1 ``.bag`` file. Each IMU message goes through the same per-message logic
as the estimator node (:mod:`sins_ukf_ros.runner`), configured from the same parameter
file, and the output bag ``OUT`` (ROS 2; storage ``--storage``, default the input's, sqlite3 for a
ROS 1 input) holds, at the input's receive times:

- the input IMU topic (copied; a ROS 1 message re-encoded as ROS 2);
- ``/odometry/filtered`` (nav_msgs/Odometry): what the node publishes for that message;
- with ``--truth-topic T`` (nav_msgs/Odometry, in the same world frame as the estimate): ``T``
  copied, and ``/odometry/error`` (nav_msgs/Odometry) at each estimate: position = estimate minus
  truth (world axes, m), orientation = ``q_est * conj(q_truth)`` (the rotation error about the
  world axes), twist = estimate minus truth (body axes), covariances those of the estimate, so the
  error and its own sigma travel together. Truth is interpolated linearly (orientation: nlerp) to
  the estimate's stamp; stamps outside the truth's span, or in a truth gap longer than
  ``--truth-max-gap`` seconds, get no error message.

The run is deterministic (same bag, same parameters: byte-identical messages). Every output (bag,
CSV, plots) is written to a temporary sibling and renamed into place only when the whole run
succeeds. Exit codes: 0 success, 1 a bad input or option (one line on stderr, ``process_bag:
error: ...``), 130 interrupted.

This module is the command line; the work is :func:`sins_ukf_ros.bags.process.process`.
"""

from __future__ import annotations

import argparse
import gc
import math
import sys
from collections.abc import Sequence

from sins_ukf_core.parameters import ConfigError
from sins_ukf_ros.bags.cli import OneLineParser, reporting_failure
from sins_ukf_ros.bags.io import STORAGES, BagError
from sins_ukf_ros.bags.process import PROG, process


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog=PROG,
        description="Run the sins_ukf estimator over the IMU topic of a ROS 1 or ROS 2 bag and write a ROS 2 "
                    "bag with the IMU topic, /odometry/filtered and (with --truth-topic) the truth and "
                    "/odometry/error.")
    parser.add_argument("input", help="ROS 2 bag (directory, .db3 or .mcap) or ROS 1 .bag file")
    parser.add_argument("--imu-topic", default="/imu/data", help="sensor_msgs/Imu topic (default /imu/data)")
    parser.add_argument("--params", required=True,
                        help="the estimator node's parameter file (e.g. params/estimator.yaml)")
    parser.add_argument("--output", "-o", required=True, help="output ROS 2 bag directory (must not exist)")
    parser.add_argument("--storage", choices=STORAGES,
                        help="output storage (default: the input's; sqlite3 for a ROS 1 input)")
    parser.add_argument("--truth-topic", help="nav_msgs/Odometry ground truth in the estimate's world frame")
    parser.add_argument("--truth-max-gap", type=float, default=0.5, metavar="S",
                        help="no error across truth gaps longer than this, s (default 0.5)")
    parser.add_argument("--csv", help="also write one CSV row per IMU message here")
    parser.add_argument("--plots", help="also write PNG plots into this directory")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing output bag")
    parser.add_argument("--quiet", "-q", action="store_true", help="no progress bar, no summary")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Console entry point; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    # The modules, the typestore and the parameters live as long as the run; frozen, the garbage
    # collector's full collections no longer walk them, which cost a third of the run time.
    gc.freeze()
    with reporting_failure(PROG, (BagError, ConfigError), one_line=False) as failure:
        if not (math.isfinite(args.truth_max_gap) and args.truth_max_gap > 0):
            raise BagError(f"--truth-max-gap: {args.truth_max_gap!r} must be a positive number of seconds")
        summary = process(args.input, args.imu_topic, args.params, args.output, args.storage,
                          args.truth_topic, args.csv, args.plots, args.overwrite, args.quiet,
                          args.truth_max_gap)
    if failure.exit_code:
        return failure.exit_code
    if not args.quiet:
        sys.stdout.write(summary.text())
        if summary.messages and summary.published == 0:
            sys.stdout.write("warning: no odometry was published (see 'answered' and 'rejected')\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
