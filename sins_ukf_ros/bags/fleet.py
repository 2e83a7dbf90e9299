"""What ``sins-ukf-fleet`` (:mod:`sins_ukf_ros.fleet`, the command) does per bag and keeps between
runs, without Dask: the bags an input names (:func:`expand_inputs`), one bag's task
(:func:`run_bag`: :func:`~sins_ukf_ros.bags.process.process`, the work of ``process_bag``, on it
alone), its row of the fleet table (:func:`summary_row`), the manifest of finished bags
(:class:`Manifest`) and the table (:func:`write_table`).

A bag's outputs go to ``DIR/<name>/``: the ROS 2 bag ``bag``, with ``--csv`` ``<name>.csv``, with
``--tum`` ``<name>.tum`` and ``<name>_truth.tum``; ``<name>`` is the input's name without its
suffix (``run.bag``, ``run.mcap`` and a folder ``run`` are all ``run``, so two inputs of one name
are refused).

The manifest (``DIR/manifest.json``) records each bag that finished with the SHA-256 of its input
(every file of a bag folder, by relative path), of the parameter file and of the options (the
playback window among them: a bag processed over another window is another result): a
re-run skips a bag whose hash is unchanged and reprocesses one whose input, parameters or
options changed, or whose code changed: the hash takes in :func:`code_digest` (the package's
version, the compiled kernels' ``SOURCES_SHA256`` and every source file of ``sins_ukf_core`` and
``sins_ukf_ros``), so after an update of the filter a re-run processes every bag again. A failed
bag is not recorded, so a re-run tries it again.
"""

from __future__ import annotations

import csv
import functools
import glob
import hashlib
import io
import json
import math
import os
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sins_ukf_core.parameters import ConfigError, parameter_file_chain
from sins_ukf_ros.bags.io import BagError, atomic_write_bytes
from sins_ukf_ros.bags.process import process
from sins_ukf_ros.bags.report import Summary, error_statistics
from sins_ukf_ros.bags.window import PlaybackWindow

BAG_SUFFIXES = (".bag", ".mcap", ".db3")
"""Files that are bags on their own (a ROS 1 bag, a bare ROS 2 storage file); a folder is a ROS 2
bag when it holds ``metadata.yaml``."""
MANIFEST = "manifest.json"
TABLE = "fleet.csv"
HASH_CHUNK = 1 << 20


def expand_inputs(inputs: Iterable[str]) -> list[Path]:
    """The bags ``inputs`` name, in order, each once: a bag (file or ROS 2 folder) itself, a glob's
    matches (sorted), a folder's bags found below it (sorted; a ROS 2 bag folder is not entered).
    :class:`BagError` for an input that names none."""
    found: list[Path] = []
    for text in inputs:
        paths = [Path(p) for p in sorted(glob.glob(text))] if glob.has_magic(text) else [Path(text)]
        bags = [bag for path in paths for bag in _bags_at(path)]
        if not bags:
            raise BagError(f"{text}: no bag there (a .bag/.mcap/.db3 file, a ROS 2 bag folder, or a folder "
                           f"or glob of them)")
        # Absolute, not resolved: a bag reached through a symbolic link keeps the link's name.
        found += [Path(os.path.abspath(bag)) for bag in bags]
    return list(dict.fromkeys(found))


def _bags_at(path: Path) -> list[Path]:
    if path.is_file():
        return [path] if path.suffix in BAG_SUFFIXES else []
    if not path.is_dir():
        return []
    if (path / "metadata.yaml").is_file():
        return [path]
    bags, seen = [], set()
    # Linked folders followed (a folder of links to bags found only the linked files), each real
    # folder once (a link back up would loop).
    for root, dirs, files in os.walk(path, followlinks=True):
        if os.path.realpath(root) in seen:
            dirs.clear()
            continue
        seen.add(os.path.realpath(root))
        if "metadata.yaml" in files:
            bags.append(Path(root))
            dirs.clear()
            continue
        dirs.sort()
        bags += [Path(root) / name for name in sorted(files) if Path(name).suffix in BAG_SUFFIXES]
    return sorted(bags)


def bag_name(path: Path) -> str:
    """A bag's name in DIR: its file name without the suffix, or its folder's name."""
    return path.stem if path.is_file() else path.name


def content_hash(paths: Iterable[Path], extra: str = "") -> str:
    """SHA-256 over the files (a folder: every file below it, by relative path) and ``extra``."""
    digest = hashlib.sha256()
    for path in paths:
        files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
        for file in files:
            digest.update(str(file.relative_to(path) if path.is_dir() else file.name).encode() + b"\0")
            with open(file, "rb") as stream:
                while chunk := stream.read(HASH_CHUNK):
                    digest.update(chunk)
    digest.update(extra.encode())
    return digest.hexdigest()


@functools.cache
def code_digest() -> str:
    """What the processing code is, for the manifest's hash, computed once per process (a worker's
    own: the code that processes the bag): the package's version, the compiled kernels'
    :data:`~sins_ukf_core.compiled.step.SOURCES_SHA256` and the SHA-256 of every ``.py`` file of
    ``sins_ukf_core`` and ``sins_ukf_ros`` (by relative path; about 120 files, 1.4 MB, a few ms).
    Every source file, not only the filter's: a change anywhere (a conversion, a default) may
    change an output, and a needless re-run costs time where a wrong skip costs a wrong result."""
    from importlib.metadata import PackageNotFoundError, version

    import sins_ukf_core
    from sins_ukf_core.compiled.step import SOURCES_SHA256

    try:
        package = version("sins_ukf_ros")
    except PackageNotFoundError:  # a source tree on the path, not installed
        package = "not installed"
    root = Path(sins_ukf_core.__file__).resolve().parent.parent
    files = sorted(p for name in ("sins_ukf_core", "sins_ukf_ros") for p in (root / name).rglob("*.py"))
    digest = hashlib.sha256(f"sins_ukf_ros {package} kernels {SOURCES_SHA256}".encode())
    for file in files:
        digest.update(str(file.relative_to(root)).encode() + b"\0" + file.read_bytes())
    return f"{package}+{SOURCES_SHA256}+{digest.hexdigest()[:16]}"


@dataclass(frozen=True)
class BagJob:
    """One bag's task: what :func:`run_bag` needs, picklable (paths absolute: a worker may run
    elsewhere on a shared file system). ``options``: :func:`~sins_ukf_ros.bags.process.process`'s
    keyword options (topics, truth, reorder window, storage); ``recorded``: the manifest's hash
    for this bag, or None; ``window``: the part of the bag read (``--start-offset``,
    ``--playback-duration``; None: the whole bag)."""

    name: str
    input: str
    params: str
    out_dir: str
    options: Mapping[str, Any] = field(default_factory=dict)
    csv: bool = False
    tum: bool = False
    recorded: str | None = None
    window: PlaybackWindow | None = None


@dataclass
class BagResult:
    """What a task returns: ``status`` ``processed``, ``skipped`` (its hash is the manifest's) or
    ``failed`` (``error``: the one-line reason); ``row``: the fleet table's row."""

    name: str
    input: str
    status: str
    hash: str = ""
    row: dict[str, Any] = field(default_factory=dict)
    error: str = ""
    wall_s: float = 0.0


def run_bag(job: BagJob) -> BagResult:
    """One bag, as ``process_bag INPUT --params P --output DIR/<name>/bag ...`` would process it
    alone (not pipelined: a fleet already has one worker per core; the output is the same either
    way). A bad bag (:class:`BagError`, :class:`ConfigError`, an ``OSError``) is a failed result,
    not an exception, so that it fails alone; its outputs are not written (``process`` renames
    them into place only at the end)."""
    tic = time.perf_counter()
    result = BagResult(job.name, job.input, "failed")
    try:
        # The window by its repr: both fields, floats to the last bit (another offset, another hash).
        options = json.dumps(dict(job.options), sort_keys=True) + f"csv={job.csv} tum={job.tum} " \
            f"window={job.window!r} code={code_digest()}"
        # every file of an overlay's chain (its base_file's and theirs): the parameters it processes with
        result.hash = content_hash([Path(job.input), *parameter_file_chain(job.params)], options)
        out = Path(job.out_dir) / job.name
        if job.recorded == result.hash and _outputs_present(job, out):
            result.status = "skipped"
            return result
        out.mkdir(parents=True, exist_ok=True)
        summary = process(job.input, params=job.params, output=out / "bag", overwrite=True, quiet=True,
                          pipelined=False, csv=out / f"{job.name}.csv" if job.csv else None,
                          tum=out / f"{job.name}.tum" if job.tum else None, window=job.window,
                          **job.options)
        result.row, result.status = summary_row(summary), "processed"
    except (BagError, ConfigError) as error:
        result.error = " ".join(str(error).split())
    except OSError as error:
        result.error = f"{error.filename or ''}: {error.strerror or error}"
    result.wall_s = time.perf_counter() - tic
    return result


def _outputs_present(job: BagJob, out: Path) -> bool:
    """Whether the outputs of ``job`` a finished run leaves under ``out`` are all there: a recorded
    bag whose outputs were removed since is processed again, not reported done."""
    wanted = [out / "bag"] + [out / f"{job.name}.{kind}" for kind, on in (("csv", job.csv), ("tum", job.tum))
                              if on]
    return all(path.exists() for path in wanted)


def summary_row(summary: Summary) -> dict[str, Any]:
    """A bag's row of the fleet table from its :class:`Summary`: the stamps' span, the IMU messages,
    the odometry published, the rejections (in all and by reason), the final position sigma
    (ENU, m), the aiding counts (per input as received and refused before the core, per core
    sensor as the core applied or rejected them), the health monitor's state and, with a truth,
    the error statistics (:func:`~sins_ukf_ros.bags.report.error_statistics`)."""
    s = summary
    span = (s.last_stamp_ns - s.first_stamp_ns) * 1e-9 if s.first_stamp_ns is not None and \
        s.last_stamp_ns is not None else 0.0
    row: dict[str, Any] = {"duration_s": span, "imu_messages": s.messages, "published": s.published,
                           "rejected": s.rejected_total, "health": s.health_state,
                           "processing_s": round(s.startup_s + s.processing_s + s.finishing_s, 3)}
    row |= {f"rejected_{reason}": n for reason, n in sorted(s.rejected.items())}
    if s.final is not None:
        sigma = np.sqrt(np.diag(np.asarray(s.final.pose_covariance).reshape(6, 6))[:3])
        row |= {f"final_sigma_{axis}_m": float(v) for axis, v in zip("enu", sigma, strict=True)}
    for kind, counts in sorted(s.aiding_inputs.items()):
        row |= {f"aiding_{kind}_{k}": v for k, v in sorted(counts.items()) if v}
    for sensor, counts in sorted(s.aiding_sensors.items()):
        row |= {f"core_{sensor}_{k}": v for k, v in sorted(counts.items()) if v}
    if s.errors_m:
        stats = error_statistics(np.array(s.errors_m), np.array(s.sigmas_m))
        row |= {"compared": len(s.errors_m), "horizontal_rmse_m": stats["horizontal_rmse_m"],
                "rmse_3d_m": stats["rmse_3d_m"], "inside_3_sigma_percent": stats["inside_3_sigma_percent"]}
    # The manifest is JSON: any numpy scalar a summary field holds as a Python number.
    return {key: value.item() if isinstance(value, np.generic) else value for key, value in row.items()}


class Manifest:
    """``DIR/manifest.json``: ``{"bags": {name: {"input", "hash", "row"}}}``, the bags that finished,
    written whole through a temporary sibling after each one (an interrupted fleet keeps what it
    finished)."""

    def __init__(self, directory: Path) -> None:
        self.path = directory / MANIFEST
        self.bags: dict[str, dict[str, Any]] = {}
        if self.path.is_file():
            try:
                self.bags = dict(json.loads(self.path.read_text(encoding="utf-8"))["bags"])
                # each entry as record() writes it (a hand-edited one crashed the run)
                bad = next((name for name, entry in self.bags.items() if not _entry(entry)), None)
            except (ValueError, KeyError, TypeError) as error:
                raise BagError(f"{self.path}: not a fleet manifest ({error}); move it away to start afresh") \
                    from None
            if bad is not None:
                raise BagError(f"{self.path}: bag {bad!r}: not an entry of a fleet manifest; move it away "
                               "to start afresh")

    def recorded(self, name: str) -> str | None:
        return self.bags.get(name, {}).get("hash")

    def record(self, result: BagResult) -> None:
        self.bags[result.name] = {"input": result.input, "hash": result.hash, "row": result.row}
        atomic_write_bytes(self.path, json.dumps({"bags": self.bags}, indent=1, sort_keys=True).encode())


def _entry(entry: Any) -> bool:
    """Whether ``entry`` is a manifest's record of a bag: its input and hash strings, its row of
    the scalars :func:`summary_row` makes (:meth:`Manifest.record`)."""
    return (isinstance(entry, dict) and isinstance(entry.get("input"), str)
            and isinstance(entry.get("hash"), str) and isinstance(entry.get("row"), dict)
            and all(v is None or isinstance(v, (str, int, float)) for v in entry["row"].values()))


FIRST_COLUMNS = ("bag", "input", "status", "error", "duration_s", "imu_messages", "published", "rejected")


def write_table(path: Path, results: Iterable[BagResult], manifest: Manifest) -> None:
    """The fleet table: one row per bag (a skipped bag's row from the manifest), the columns
    :data:`FIRST_COLUMNS` then every other column any row has, sorted; empty where a bag has none."""
    rows = []
    for result in results:
        row = manifest.bags.get(result.name, {}).get("row", {}) if result.status == "skipped" else result.row
        rows.append({"bag": result.name, "input": result.input, "status": result.status,
                     "error": result.error} | {k: _cell(v) for k, v in row.items()})
    others = sorted({key for row in rows for key in row} - set(FIRST_COLUMNS))
    text = io.StringIO()
    writer = csv.DictWriter(text, [*FIRST_COLUMNS, *others], lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_bytes(path, text.getvalue().encode())


def _cell(value: Any) -> Any:
    return repr(float(value)) if isinstance(value, float) and math.isfinite(value) else value
