"""What ``sins-ukf-allan`` writes: the Allan deviation plot, the estimator's parameter fragment, the
``imu_profile`` entry, and the summary it prints.

- ``allan.png``: one panel per triad (gyro in deg/s, accelerometer in mg), each axis' measured
  Allan deviation with its 1-sigma band (:func:`sins_ukf_core.allan.relative_error`), the fitted
  model and, dashed, the asymptote of each term the axis resolves (the slope -1/2, 0, +1/2 lines
  whose levels are the figures). matplotlib with the Agg backend, imported only here; no
  "Software" metadata, so the bytes depend on the data alone.
- ``allan_params.yaml``: ``/**: ros__parameters:`` with the keys of
  :func:`sins_ukf_core.allan.estimator_fragment`: a second ``--params-file`` for the node, or keys
  to copy into a parameter file (it loads as the estimator's own parameters).
- ``allan_profile.yaml``: an :class:`sins_ukf_core.imu_grades.ImuGrade`'s fields (the shape of an
  ``IMU_GRADES`` entry), for a new named profile.
"""

from __future__ import annotations

import io
import textwrap
from dataclasses import asdict
from pathlib import Path
from typing import Any

import yaml

from sins_ukf_core import allan
from sins_ukf_core.constants import DEG
from sins_ukf_core.imu_grades import MG_M_S2, ImuGrade
from sins_ukf_ros.bags.io import atomic_write_bytes

FIT_TERMS = ("white", "bias_instability", "rate_random_walk", "gauss_markov")
"""The terms the filter takes, reported and drawn (quantisation and rate ramp are fitted so that
they do not bend these, and drawn only as part of the model)."""
_NAMES = {"white": ("ARW", "VRW"), "bias_instability": ("bias instability",) * 2,
          "rate_random_walk": ("rate random walk", "accel. random walk"),
          "gauss_markov": ("Gauss-Markov bias",) * 2}
_PLOT_UNIT = {"gyro": (1.0 / DEG, "deg/s"), "accel": (1.0 / MG_M_S2, "mg")}


def write_plot(path: Path, triads: dict[str, allan.TriadNoise], title: str) -> None:
    """``allan.png`` (module docstring) for ``triads`` ("gyro", "accel")."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, panels = plt.subplots(1, len(triads), figsize=(6.5 * len(triads), 5.5), squeeze=False)
    for ax, (name, triad) in zip(panels[0], triads.items(), strict=True):
        scale, unit = _PLOT_UNIT[name]
        for axis_name, axis, colour in zip("xyz", triad.axes, ("C0", "C1", "C2"), strict=True):
            adev, err = axis.adev * scale, axis.relative_error
            ax.loglog(axis.tau_s, adev, color=colour, label=f"{axis_name}: measured")
            ax.fill_between(axis.tau_s, adev * (1 - err), adev * (1 + err), color=colour, alpha=0.15)
            ax.loglog(axis.tau_s, axis.model() * scale, ":", color=colour, linewidth=1)
            for term in FIT_TERMS:
                if axis.resolved(term):
                    line = allan.term_adev(term, axis.coefficients[term], axis.correlation_time_s,
                                           axis.tau_s) * scale
                    ax.loglog(axis.tau_s, line, "--", color=colour, linewidth=0.8, alpha=0.7)
        ax.set_xlabel("averaging time tau, s")
        ax.set_ylabel(f"Allan deviation, {unit}")
        ax.set_title(f"{name}: {triad.duration_s / 3600:.2f} h at {triad.rate_hz:.4g} Hz")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"{title}\nband: 1 sigma; dashed: each fitted term (slopes -1/2, 0, +1/2, the "
                 "Gauss-Markov hump); dotted: their sum", fontsize=10)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=90, metadata={"Software": None})
    atomic_write_bytes(path, buffer.getvalue())
    plt.close(fig)


def _yaml_text(header: list[str], data: dict[str, Any]) -> bytes:
    lines = [f"# {line}" if line else "#" for line in header]
    return ("\n".join(lines) + "\n" + yaml.safe_dump(data, sort_keys=False)).encode()


def write_params(path: Path, fragment: dict[str, float], source: str, correlation_time_s: float) -> None:
    """``allan_params.yaml``: the estimator keys of ``fragment`` in the ROS parameter-file form."""
    header = textwrap.wrap(
        f"Estimator noise parameters from the Allan deviation of {source} (sins-ukf-allan). Reading "
        "noises: the white-noise density of the largest axis x sqrt(the recording's rate), so for an IMU "
        "read at that rate. Bias random walks: sqrt(K^2 + 2 sigma^2 / T_c + 2 B^2 / tau_c) of the terms "
        "an axis resolves (rate random walk K, Gauss-Markov sigma with its T_c, flicker floor B with "
        f"tau_c = {correlation_time_s:g} s), the largest axis'. A key is absent when no axis resolves "
        "its terms (too short a recording; for the reading noise, readings filtered inside the sensor or "
        "an IMU that moved): the imu_profile's value then stays. Use as a second --params-file "
        "after the robot's own, or copy the keys into it.", 96)
    values = {key: float(f"{value:.6g}") for key, value in fragment.items()}
    atomic_write_bytes(path, _yaml_text(header, {"/**": {"ros__parameters": values}}))


def write_profile(path: Path, grade: ImuGrade) -> None:
    """``allan_profile.yaml``: ``grade``'s fields, data-sheet units."""
    header = textwrap.wrap(
        "An imu_profile entry (sins_ukf_core/imu_grades.py, ImuGrade fields, data-sheet units). "
        "Measured: output_rate_hz, the noise densities and, where resolved, the bias instabilities "
        "(Gauss-Markov sigma, else flicker floor) and the correlation time (the gyro's Gauss-Markov "
        "T_c, else the accelerometer's); the rest is the base profile's, as is what was not resolved: "
        "a still recording cannot give turn-on biases (several power-ups) or scale factors (rotations).", 96)
    fields = {k: (float(f"{v:.6g}") if isinstance(v, float) else v) for k, v in asdict(grade).items()}
    atomic_write_bytes(path, _yaml_text(header, fields))


def summary(triads: dict[str, allan.TriadNoise], sampling: allan.Sampling) -> str:
    """The figures per triad and axis in navigation units, with each term's region (or "not
    resolved"), and the recording's timing."""
    first = next(iter(triads.values()))
    lines = [f"{first.samples} readings over {first.duration_s:.1f} s at {sampling.rate_hz:.6g} Hz; "
             f"{sampling.gaps} gaps missing {sampling.missing} readings"]
    for name, triad in triads.items():
        gyro = name == "gyro"
        for axis_name, axis in zip("xyz", triad.axes, strict=True):
            parts = []
            for term in FIT_TERMS:
                value, unit = allan.navigation_units(term, axis.coefficients[term], gyro)
                region = axis.regions[term]
                where = f"tau {region[0]:.3g}-{region[1]:.3g} s" if region else "not resolved"
                if term == "gauss_markov" and axis.correlation_time_s is not None:
                    where = f"T_c {axis.correlation_time_s:.3g} s, {where}"
                parts.append(f"{_NAMES[term][0 if gyro else 1]} {value:.4g} {unit} ({where})")
            lines.append(f"{name} {axis_name}: " + "; ".join(parts))
    return "\n".join(lines)

