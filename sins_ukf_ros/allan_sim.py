"""A still recording of the simulated ADIS16354, as the CSV ``sins-ukf-allan`` reads (docs/allan.md).

::

    python -m sins_ukf_ros.allan_sim --output OUTPUT.csv [--hours H] [--rate HZ] [--seed N]
                                     [--mode ideal|real]

:class:`sins_ukf_core.sim.imu.SimulatedImu` (the default profile, the ADIS16354's figures) on a
stationary trajectory, on the direct path at ``--rate`` (default 10 Hz: the white noise is a
density, so a reduced rate keeps it and keeps an hours-long record small; the part's own 819.2 Hz
and FIR only matter below 0.1 s). ``real`` (default) has the Gauss-Markov in-run bias, turn-on
bias, scale factor and quantisation; ``ideal`` white noise only.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from sins_ukf_core.sim.imu import SimulatedImu
from sins_ukf_core.sim.trajectory import stationary
from sins_ukf_ros.allan_io import Recording, write_csv


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="allan_sim", description=__doc__.splitlines()[0])
    parser.add_argument("--output", required=True, help="CSV file to write")
    parser.add_argument("--hours", type=float, default=4.0, help="record length, h (default 4)")
    parser.add_argument("--rate", type=float, default=10.0, help="output rate, Hz (default 10)")
    parser.add_argument("--seed", type=int, default=1, help="random seed (default 1)")
    parser.add_argument("--mode", choices=("ideal", "real"), default="real",
                        help="sensor model (default real)")
    args = parser.parse_args(argv)
    data = SimulatedImu(mode=args.mode, seed=args.seed).generate(stationary(), 3600.0 * args.hours,
                                                                 output_rate_hz=args.rate)
    write_csv(args.output, Recording(data.t, data.accel_b, data.gyro_b))
    return 0


if __name__ == "__main__":
    sys.exit(main())
