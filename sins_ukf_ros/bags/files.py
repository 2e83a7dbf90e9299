"""What ``process_bag`` writes beside its output bag (the CSV, the TUM files, the plots): where they
may go, checked before any work, and how they appear, with the bag or not at all."""

from __future__ import annotations

import os
from pathlib import Path

from sins_ukf_ros.bags.io import BagError, OutputBag, check_output_path, staged_bytes
from sins_ukf_ros.bags.plots import write_plots
from sins_ukf_ros.bags.report import SeriesRecorder
from sins_ukf_ros.bags.smoothed import SmoothedOutputs, smoothed_tum_path


def check_output_paths(output: Path, overwrite: bool, csv: str | Path | None, plots: str | Path | None,
                        tum: str | Path | None, input_path: str | Path = "") -> None:
    """:class:`BagError` now, before any work, if an output cannot be written where asked, or would
    replace the input or a folder holding it (processed onto itself with ``--overwrite``, a bag lost
    its truth topic for good: the output holds only what the run writes)."""
    source, target = Path(input_path).resolve(), output.resolve()
    if input_path and (source == target or target in source.parents):
        raise BagError(f"{output}: the output would replace the input {input_path}")
    check_output_path(output, overwrite)
    for extra in (csv, plots, tum):
        if extra is not None and not Path(extra).parent.is_dir():
            raise BagError(f"{extra}: parent directory {Path(extra).parent} does not exist")
    for name, path in (("--csv", csv), ("--tum", tum)):
        if path is not None and Path(path).is_dir():
            raise BagError(f"{name} {path}: is a folder, not a file")
    if plots is not None and Path(plots).exists() and not Path(plots).is_dir():
        raise BagError(f"--plots {plots}: exists and is not a folder")


def tum_paths(tum: str | Path) -> tuple[Path, Path]:
    """``--tum FILE``: the estimate's file, FILE, and the truth's, FILE's stem with ``_truth``
    (``run.tum``: ``run.tum`` and ``run_truth.tum``)."""
    path = Path(tum)
    return path, path.with_name(f"{path.stem}_truth{path.suffix}")


def finish_outputs(out: OutputBag, series: SeriesRecorder, csv: str | Path | None, plots: str | Path | None,
            tum: str | Path | None, title: str, smoothed: SmoothedOutputs | None = None) -> None:
    """The CSV and TUM files staged beside their places, the plots, the bag renamed into place, and
    only then the files: a failure on the way leaves none of them (a ``--plots`` that could not be
    written left the run's CSV and TUM files behind, beside no bag)."""
    files = [] if csv is None else [(Path(csv), series.csv_bytes())]
    if tum is not None:
        files += list(zip(tum_paths(tum), series.tum_bytes(), strict=True))
        if smoothed is not None:
            files.append((smoothed_tum_path(tum), smoothed.series.tum_bytes()[0]))
    staged: list[tuple[Path, Path]] = []
    try:
        staged = [(staged_bytes(path, data), path) for path, data in files]
        if plots is not None and series.t:
            write_plots(series, Path(plots), title, None if smoothed is None else smoothed.series)
        out.commit()
    except BaseException:
        for tmp, _ in staged:
            tmp.unlink(missing_ok=True)
        raise
    for tmp, path in staged:
        os.replace(tmp, path)
