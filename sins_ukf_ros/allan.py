"""``sins-ukf-allan``: the IMU's noise figures from a still recording, by its Allan deviation.

::

    sins-ukf-allan INPUT [--imu-topic /imu/data] [--from S] [--to S] [--out DIR]
                   [--correlation-time S] [--base-profile NAME] [--quiet]

``INPUT`` is a bag (ROS 1 or ROS 2; ``--imu-topic``, sensor_msgs/Imu) or a ``.csv`` file (columns
in :mod:`sins_ukf_ros.allan_io`); ``--from``/``--to`` cut it to a window, in seconds since its first
reading. The IMU must not move over the window (a still robot, engine off: motion and vibration
are read as noise). The work is :mod:`sins_ukf_core.allan`: per axis the overlapping Allan
deviation and the fitted white noise (angle / velocity random walk), bias instability and rate
random walk; printed in navigation units, and written to ``DIR`` (default ``allan``, made if
missing): ``allan.png``, ``allan_params.yaml`` (the estimator's noise and bias random-walk
parameters) and ``allan_profile.yaml`` (an ``imu_profile`` entry), see
:mod:`sins_ukf_ros.allan_outputs`. ``--correlation-time`` is the Gauss-Markov correlation time the
bias instability becomes a random walk with (default the base profile's); ``--base-profile``
(default adis16354) gives the figures a still recording cannot (turn-on biases, scale factors).

Exit codes: 0 success, 1 a bad input (one line on stderr, ``sins-ukf-allan: error: ...``), 2 a bad
option, 130 interrupted, 143 terminated; a failed run writes nothing.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

from sins_ukf_core import allan
from sins_ukf_core.config import EstimatorConfig
from sins_ukf_core.imu_grades import IMU_GRADES
from sins_ukf_core.parameters import ConfigError
from sins_ukf_ros import allan_outputs
from sins_ukf_ros.allan_io import Recording, RecordingError, read_bag, read_csv
from sins_ukf_ros.bags.cli import OneLineParser, reporting_failure
from sins_ukf_ros.bags.io import BagError

PROG = "sins-ukf-allan"


def _parser() -> OneLineParser:
    parser = OneLineParser(prog=PROG, description="Allan deviation of a still IMU recording and the noise "
                           "parameters it gives (see docs/allan.md).")
    parser.add_argument("input", help="a bag (ROS 1 .bag, ROS 2 directory, .db3, .mcap) or a .csv file")
    parser.add_argument("--imu-topic", default="/imu/data", help="sensor_msgs/Imu topic of a bag")
    parser.add_argument("--from", dest="from_s", type=float, metavar="S",
                        help="start, s after the first reading")
    parser.add_argument("--to", dest="to_s", type=float, metavar="S", help="end, s after the first reading")
    parser.add_argument("--out", default="allan", help="output directory (default allan)")
    parser.add_argument("--correlation-time", type=float, metavar="S",
                        help="bias-instability correlation time, s (default the base profile's)")
    parser.add_argument("--base-profile", choices=tuple(IMU_GRADES), default="adis16354",
                        help="profile of the figures a still recording cannot give (default adis16354)")
    parser.add_argument("--quiet", "-q", action="store_true", help="print nothing on success")
    return parser


def _read(path: str, topic: str) -> Recording:
    if Path(path).suffix.lower() == ".csv":
        return read_csv(path)
    return read_bag(path, topic)


def run(args: object) -> str:
    """Read, analyse and write; returns the summary."""
    recording = _read(args.input, args.imu_topic).window(args.from_s, args.to_s)
    timing = allan.sampling(recording.t_s)
    triads = {"gyro": allan.analyse_triad(recording.gyro_b, timing.rate_hz),
              "accel": allan.analyse_triad(recording.accel_b, timing.rate_hz)}
    base = IMU_GRADES[args.base_profile]
    correlation_time_s = args.correlation_time
    if correlation_time_s is None:
        correlation_time_s = base.bias_correlation_time_s
    if not correlation_time_s > 0:
        raise ValueError(f"--correlation-time: {correlation_time_s!r} must be positive")
    source = Path(args.input).name
    fragment = allan.estimator_fragment(triads["gyro"], triads["accel"], correlation_time_s)
    try:  # a file the estimator refuses is no output (a moving IMU gives figures out of its ranges)
        EstimatorConfig.from_dict(fragment)
    except ConfigError as error:
        raise ConfigError(f"the figures are outside what the estimator takes, was the IMU still? "
                          f"({error})") from None
    grade = allan.profile_entry(triads["gyro"], triads["accel"], base,
                                f"sins-ukf-allan on {source}; base profile {args.base_profile}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    allan_outputs.write_plot(out / "allan.png", triads, f"Allan deviation: {source}")
    allan_outputs.write_params(out / "allan_params.yaml", fragment, source, correlation_time_s)
    allan_outputs.write_profile(out / "allan_profile.yaml", grade)
    written = f"wrote {out}/allan.png, allan_params.yaml, allan_profile.yaml"
    return allan_outputs.summary(triads, timing) + "\n" + written


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    with reporting_failure(PROG, (BagError, RecordingError, ValueError, ConfigError)) as failure:
        text = run(args)
        if not args.quiet:
            print(text)
    return failure.exit_code


if __name__ == "__main__":
    sys.exit(main())
