"""process_bag's outputs made a chunk at a time as arrays (sins_ukf_ros.bags.outputs): each piece
bit for bit the per-output code it stands for (the Odometry CDR, the odometry numbers, the truth
in the world frame, the error), written out here where that code is now the one-row case of the
batched one, and a whole run's bag, CSV and TUM files byte for byte the per-output path's."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
from rosbags.highlevel import AnyReader

from sins_ukf_core import earth
from sins_ukf_core import quaternion as quat
from sins_ukf_core.world import WorldFrame
from sins_ukf_ros import cdr
from sins_ukf_ros import conversions as cv
from sins_ukf_ros.bags.truth import TruthRows, TruthTopic, TruthTrack, error_table
from sins_ukf_ros.odometry_table import odometry_table
from sins_ukf_ros.runner import EstimatorRunner

ROOT = Path(__file__).resolve().parents[1]


def _wide(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """Numbers over the whole float range, signs and subnormals included."""
    return rng.standard_normal(shape) * 10.0 ** rng.integers(-310, 300, shape)


def test_odometry_cdr_rows_are_odometry_cdr_bytes() -> None:
    rng = np.random.default_rng(21)
    table = _wide(rng, (40, 85))
    table[3, 5], table[7, 0], table[8, 60] = math.nan, math.inf, -0.0
    sec = rng.integers(-2**31, 2**31 - 1, 40).tolist()
    nanosec = rng.integers(0, 10**9, 40).tolist()
    for frames in (("map", "base_link"), ("", "x"), ("odom", "a_longer_child_frame"), ("ünïcode", "b")):
        got = cdr.odometry_cdr_rows(table, sec, nanosec, *frames)
        want = [cdr.odometry_cdr(cv.odometry_fields_of_row(row), s, n, *frames)
                for row, s, n in zip(table.tolist(), sec, nanosec, strict=True)]
        assert got == want, frames


def _solutions(rng: np.random.Generator, n: int) -> SimpleNamespace:
    """A batched solution's ENU odometry numbers, positive definite covariances, quaternions of
    every scale (overflowing and underflowing squares among them)."""
    a = rng.standard_normal((2, n, 6, 6))
    cov = a @ np.swapaxes(a, -1, -2) + 0.1 * np.eye(6)
    q = rng.standard_normal((n, 4)) * 10.0 ** rng.integers(-200, 200, (n, 1))
    return SimpleNamespace(p_n=rng.standard_normal((n, 3)) * 1e4, v_b=rng.standard_normal((n, 3)),
                           w_eb_b=rng.standard_normal((n, 3)), q_nb=q, cov_pose_n=cov[0], cov_twist_b=cov[1])


def test_odometry_table_rows_are_the_fields_batch() -> None:
    rng = np.random.default_rng(22)
    solution = _solutions(rng, 500)
    table, ok = odometry_table(solution)
    fields = cv.odometry_fields_batch(solution)
    assert ok.all() and all(f is not None for f in fields)
    for row, f in zip(table.tolist(), fields, strict=True):
        assert cv.odometry_fields_of_row(row) == f  # every float equal, none NaN
    solution.q_nb[17] = 0.0  # no rotation: the checked path's
    solution.v_b[40, 1] = math.nan  # not finite: that row to the checked path
    _, ok = odometry_table(solution)
    assert [f is None for f in cv.odometry_fields_batch(solution)] == (~ok).tolist()
    assert not ok[17] and not ok[40] and ok.sum() == 498
    # a covariance not positive definite beside a row that is not finite: still found (it was not
    # checked once any row was not finite, and went out unrepaired: review), so the whole batch
    # goes to the checked path
    solution.cov_pose_n[300, 2, 2] = -5.0
    _, ok = odometry_table(solution)
    assert not ok.any()
    assert all(f is None for f in cv.odometry_fields_batch(solution))


def _earth_track(rng: np.random.Generator, n: int) -> TruthTrack:
    t = np.cumsum(rng.integers(1_000_000, 30_000_000, n)).astype(np.int64)
    t[n // 2:] += 10**9  # a gap: no truth inside it
    r = earth.geodetic_to_ecef(0.66, -2.14, 40.0) + rng.standard_normal((n, 3)) * 1e3
    q = rng.standard_normal((n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return TruthTrack(t, r, q, rng.standard_normal((n, 3)), rng.standard_normal((n, 3)))


def test_truth_rows_in_the_world_frame_are_the_per_stamp_ones() -> None:
    """ECEF truth put in ENU: the world frame's own one-point conversions (a matrix-vector product,
    the one-quaternion product, normalize) at each stamp, against the rows at once."""
    rng = np.random.default_rng(23)
    track = _earth_track(rng, 400)
    estimator = SimpleNamespace(world=WorldFrame.at(0.66, -2.14, 40.0))
    stamps = rng.integers(int(track.t_ns[0]) - 10**8, int(track.t_ns[-1]) + 10**8, 3000).tolist()
    stamps += track.t_ns[::9].tolist()
    topic = TruthTopic("/truth", "earth", "nav_msgs/msg/Odometry", track, [])
    found = topic.at_rows(stamps, 50_000_000, estimator, np.zeros((len(stamps), 3)))
    world = estimator.world
    compared = 0
    for k, t_ns in enumerate(stamps):
        sample = track.at(t_ns, 50_000_000)
        assert found.valid[k] == (sample is not None)
        if sample is None:
            continue
        compared += 1
        p, q, v, w = sample
        want = (world.position_of(p), quat.normalize(world.attitude_of(q)), v, w)
        for got, expected in zip((found.p[k], found.q[k], found.v[k], found.w[k]), want, strict=True):
            assert got.tobytes() == expected.tobytes()
    assert compared > 1500 and compared < len(stamps) - 300


def _error_reference(est: cv.OdometryFields, p, q, v, w) -> cv.OdometryFields:
    """The error as truth.error_fields computed it for one output (commit dc4df18)."""
    orientation: tuple[float, ...] = (math.nan,) * 4
    if q is not None:
        dq = quat.normalize(quat.multiply(cv.quaternion_from_xyzw(*est.orientation), quat.conjugate(q)))
        orientation = cv.quaternion_to_xyzw(-dq if dq[0] < 0.0 else dq)

    def difference(a, b):
        if b is None:
            return (math.nan,) * 3
        return tuple(float(x) - y for x, y in zip(a, b.tolist(), strict=True))

    return cv.OdometryFields(difference(est.position, p), orientation, est.pose_covariance,  # type: ignore[arg-type]
                             difference(est.linear, v), difference(est.angular, w), est.twist_covariance)  # type: ignore[arg-type]


def test_error_table_rows_are_the_per_output_error() -> None:
    rng = np.random.default_rng(24)
    table, _ = odometry_table(_solutions(rng, 300))
    q = rng.standard_normal((300, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)  # half of the errors' scalar parts negative
    truth = TruthRows(np.ones(300, dtype=bool), rng.standard_normal((300, 3)) * 1e4, q,
                      rng.standard_normal((300, 3)), rng.standard_normal((300, 3)))
    for rows in (truth, TruthRows(truth.valid, truth.p)):  # a full pose, a position only
        got = error_table(table, rows)
        for k, (row, est) in enumerate(zip(got.tolist(), table.tolist(), strict=True)):
            parts = [None if a is None else a[k] for a in (rows.p, rows.q, rows.v, rows.w)]
            want = _error_reference(cv.odometry_fields_of_row(est), *parts)
            got_fields = cv.odometry_fields_of_row(row)
            for name in ("position", "orientation", "linear", "angular", "pose_covariance"):
                got_bytes, want_bytes = (np.array(getattr(f, name)).tobytes() for f in (got_fields, want))
                assert got_bytes == want_bytes


def test_a_run_by_chunk_tables_is_the_per_output_run_byte_for_byte(tmp_path: Path, monkeypatch) -> None:
    """A simulated bag with its truth, fixes and wheel odometry (five chunks, the last partial)
    processed, with the smoother, with the outputs (forward and smoothed) made as tables and, with
    the tables refused, one by one (``outputs_of``, ``_write_one``): the same messages in the
    output bag, the same CSV and TUM files (the smoothed TUM among them)."""
    from sins_ukf_ros.bags import smoothed
    from sins_ukf_ros.bags.process import process
    from sins_ukf_ros.bags.record import record

    bag = tmp_path / "sim"
    record(bag, ROOT / "params" / "replay.yaml", "mcap",
           {"duration_s": 2.5, "publish_fix": True, "publish_wheel_odometry": True})
    params = tmp_path / "params.yaml"
    params.write_text((ROOT / "params" / "estimator.yaml").read_text().replace(
        "use_wheel_odometry: false", "use_wheel_odometry: true"))
    runs = {}
    for name in ("tables", "one_by_one"):
        if name == "one_by_one":
            monkeypatch.setattr(EstimatorRunner, "odometry_table_of", lambda self, snapshots: None)
            monkeypatch.setattr(smoothed, "odometry_table", lambda solution, table=smoothed.odometry_table: (
                table(solution)[0], np.zeros(len(solution.p_n), dtype=bool)))
        summary = process(bag, "/imu/data", params, tmp_path / name, truth_topic="/ground_truth/odometry",
                          csv=tmp_path / f"{name}.csv", tum=tmp_path / f"{name}.tum", quiet=True,
                          smooth=True)
        with AnyReader([tmp_path / name]) as reader:
            messages = [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]
        files = [(tmp_path / f"{name}{suffix}").read_bytes()
                 for suffix in (".csv", ".tum", "_truth.tum", "_smoothed.tum")]
        runs[name] = (summary, messages, files)
    (a, messages_a, files_a), (b, messages_b, files_b) = runs["tables"], runs["one_by_one"]
    assert messages_a == messages_b and files_a == files_b
    assert a.messages > 2000 and len(a.errors_m) > 2000
    assert (a.published, a.path_length_m, a.final) == (b.published, b.path_length_m, b.final)
    assert np.array(a.errors_m).tobytes() == np.array(b.errors_m).tobytes()
    assert np.array(a.sigmas_m).tobytes() == np.array(b.sigmas_m).tobytes()
    assert list(a.error_receive_ns) == list(b.error_receive_ns)
