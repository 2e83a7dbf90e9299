"""``process_bag --plots DIR``: the PNG figures of a run, from the series of its
:class:`~sins_ukf_ros.bags.report.SeriesRecorder`.

- ``trajectory_enu.png``: the plan view (East, North) and the height against time, with the truth
  when there is one, the raw GNSS fixes the filter took when there are any, and the estimate's
  3-sigma band on the height;
- ``position_error.png`` (with a truth topic): the error on each axis with its 3-sigma band, or
  ``position_sigma.png`` (without): the band alone;
- ``innovations.png`` (with aiding messages): each aiding input's normalised innovation
  ``sqrt(d^2 / m)`` (about 1 when sensor and filter agree; ``d^2`` the squared Mahalanobis
  distance, ``m`` the measurement's size) against time, the gated ones marked.

matplotlib is imported only here, when plots are asked for (it takes a second to import), with the
Agg backend (no display needed). Each file is written to a temporary name and renamed, without the
"Software" (matplotlib version) entry in its metadata, so the bytes depend on the run alone.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np

from sins_ukf_ros.bags.io import atomic_write_bytes
from sins_ukf_ros.bags.report import SeriesRecorder


def write_plots(series: SeriesRecorder, directory: Path, title: str,
                smoothed: SeriesRecorder | None = None) -> list[Path]:
    """The figures of ``series`` into ``directory`` (made if missing), each titled ``title``; with
    ``smoothed`` (``process_bag --smooth``) its trajectory and errors beside the forward ones."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    directory.mkdir(parents=True, exist_ok=True)
    t = np.array(series.t)
    p = np.array(series.p).reshape(-1, 3)
    sigma = np.array(series.sigma).reshape(-1, 3)
    t0 = t[0] if len(t) else 0.0
    since = t - t0
    fig = _trajectory_figure(plt, series, since, p, sigma, t0)
    if smoothed is not None and smoothed.t:
        _add_smoothed_trajectory(fig, smoothed, t0)
    written = [_save(plt, fig, title, directory / "trajectory_enu.png")]
    fig, name = _position_error_figure(plt, series, since, sigma, t0)
    if smoothed is not None and smoothed.err:
        _add_smoothed_errors(fig, smoothed, t0)
    written.append(_save(plt, fig, title, directory / name))
    if series.innovations:
        written.append(_save(plt, _innovations_figure(plt, series, t0), title, directory / "innovations.png"))
    return written


COLOURS = {"estimate": "C0", "truth": "C1", "fixes": "C2", "smoothed": "C3"}
"""One colour per source in every panel (the plan view's and the height's fixes had differed)."""
ASPECT_LIMIT = 5.0
"""The plan view is drawn to scale when its extents (East, North) differ by at most this factor;
beyond, a 1 km straight track drawn to scale is a sliver a few pixels wide, so each axis gets its
own scale and the title says so."""


def plan_view_to_scale(xy: np.ndarray) -> bool:
    """Whether the plan view of the points ``xy`` ((N, 2) East, North, m) is drawn with equal axes
    (:data:`ASPECT_LIMIT`)."""
    if len(xy) == 0:
        return True
    extent = np.ptp(xy, axis=0)
    small, large = float(extent.min()), float(extent.max())
    return large <= ASPECT_LIMIT * small or large == 0.0  # standing still: nothing to stretch


def _trajectory_figure(plt: Any, series: SeriesRecorder, since: np.ndarray, p: np.ndarray,
                       sigma: np.ndarray, t0: float) -> Any:
    """Plan view and height; ``since``: the estimates' times since ``t0``."""
    fig, (ax_xy, ax_z) = plt.subplots(1, 2, figsize=(12, 5))
    ax_xy.plot(p[:, 0], p[:, 1], color=COLOURS["estimate"], label="estimate")
    shown = [p[:, :2]]
    if series.truth_p:
        tp = np.array(series.truth_p)
        ax_xy.plot(tp[:, 0], tp[:, 1], "--", color=COLOURS["truth"], label="truth")
        ax_z.plot(np.array(series.truth_t) - t0, tp[:, 2], "--", color=COLOURS["truth"], label="truth")
        shown.append(tp[:, :2])
    if series.fixes_p:
        fp = np.array(series.fixes_p)
        ax_xy.plot(fp[:, 0], fp[:, 1], ".", markersize=3, color=COLOURS["fixes"], label="GNSS fixes (raw)")
        ax_z.plot(np.array(series.fixes_t) - t0, fp[:, 2], ".", markersize=3, color=COLOURS["fixes"],
                  label="GNSS fixes (raw)")
        shown.append(fp[:, :2])
    ax_xy.set_xlabel("East x, m")
    ax_xy.set_ylabel("North y, m")
    if plan_view_to_scale(np.concatenate(shown)):
        ax_xy.set_aspect("equal", adjustable="datalim")
        ax_xy.set_title("trajectory, ENU (plan view)")
    else:
        ax_xy.set_title("trajectory, ENU (plan view; East and North NOT to the same scale)")
    ax_xy.legend()
    ax_z.plot(since, p[:, 2], color=COLOURS["estimate"], label="estimate")
    ax_z.fill_between(since, p[:, 2] - 3 * sigma[:, 2], p[:, 2] + 3 * sigma[:, 2], alpha=0.25,
                      color=COLOURS["estimate"], label="estimate +- 3 sigma")
    ax_z.set_xlabel(f"time since {t0:.3f} s, s")
    ax_z.set_ylabel("Up z, m")
    ax_z.set_title("height")
    ax_z.legend()
    return fig


def _add_smoothed_trajectory(fig: Any, smoothed: SeriesRecorder, t0: float) -> None:
    """The smoothed plan view and height on the trajectory figure's two panels."""
    ax_xy, ax_z = fig.axes[:2]
    p = np.array(smoothed.p).reshape(-1, 3)
    ax_xy.plot(p[:, 0], p[:, 1], color=COLOURS["smoothed"], label="smoothed")
    ax_z.plot(np.array(smoothed.t) - t0, p[:, 2], color=COLOURS["smoothed"], label="smoothed")
    ax_xy.legend()
    ax_z.legend()


def _add_smoothed_errors(fig: Any, smoothed: SeriesRecorder, t0: float) -> None:
    """The smoothed error and its 3-sigma band (dashed) on each axis's panel."""
    te = np.array(smoothed.truth_t) - t0
    e, s = np.array(smoothed.err), np.array(smoothed.err_sigma)
    for i, ax in enumerate(fig.axes[:3]):
        ax.plot(te, e[:, i], color=COLOURS["smoothed"], label="smoothed error")
        ax.plot(te, 3 * s[:, i], "--", color=COLOURS["smoothed"], linewidth=0.8, label="smoothed +- 3 sigma")
        ax.plot(te, -3 * s[:, i], "--", color=COLOURS["smoothed"], linewidth=0.8)
    fig.axes[0].legend(loc="upper left")


def _position_error_figure(plt: Any, series: SeriesRecorder, since: np.ndarray, sigma: np.ndarray,
                           t0: float) -> tuple[Any, str]:
    """The error and its band per axis when a truth was compared, else the band alone; and the
    file name that says which."""
    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    if series.err:
        te = np.array(series.truth_t) - t0
        e = np.array(series.err)
        s = np.array(series.err_sigma)
        name = "position_error.png"
        for i, axis in enumerate("xyz"):
            axes[i].plot(te, e[:, i], label="error (estimate - truth)")
            axes[i].fill_between(te, -3 * s[:, i], 3 * s[:, i], alpha=0.25, label="+- 3 sigma")
            axes[i].set_ylabel(f"{axis} (ENU), m")
        axes[0].set_title("position error with its 3-sigma band")
    else:
        name = "position_sigma.png"
        for i, axis in enumerate("xyz"):
            axes[i].fill_between(since, -3 * sigma[:, i], 3 * sigma[:, i], alpha=0.25, label="+- 3 sigma")
            axes[i].set_ylabel(f"{axis} (ENU), m")
        axes[0].set_title("position 3-sigma band (no truth topic given)")
    axes[0].legend(loc="upper left")
    axes[-1].set_xlabel(f"time since {t0:.3f} s, s")
    return fig, name


def _innovations_figure(plt: Any, series: SeriesRecorder, t0: float) -> Any:
    """One panel per aiding input: the normalised innovations, the gated ones as crosses."""
    kinds = sorted(series.innovations)
    fig, axes = plt.subplots(len(kinds), 1, figsize=(10, 2.8 * len(kinds) + 1), sharex=True, squeeze=False)
    for ax, kind in zip(axes[:, 0], kinds, strict=True):
        t, value, status = zip(*series.innovations[kind], strict=True)
        t_rel, value = np.array(t) - t0, np.array(value)
        gated = np.array([s == "gated" for s in status])
        ax.plot(t_rel[~gated], value[~gated], ".", markersize=3, label="taken")
        if gated.any():
            ax.plot(t_rel[gated], value[gated], "x", markersize=4, label="gated")
        ax.axhline(1.0, color="grey", linewidth=0.8)
        ax.set_ylabel(f"{kind}\nnormalised innovation")
        ax.legend(loc="upper right")
    axes[0, 0].set_title("normalised innovation per aiding input (1: sensor and filter agree)")
    axes[-1, 0].set_xlabel(f"time since {t0:.3f} s, s")
    return fig


def _save(plt: Any, fig: Any, title: str, path: Path) -> Path:
    fig.suptitle(title)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=100, metadata={"Software": None})
    atomic_write_bytes(path, buffer.getvalue())
    plt.close(fig)
    return path
