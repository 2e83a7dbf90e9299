"""The truth track's interpolation (sins_ukf_ros.bags.truth.TruthTrack.at), made in one operation over
all its components for speed: bit for bit the per-component interpolation it replaced, written out
here as the reference, on stamps between samples, on samples, outside the span and across a gap,
with quaternions whose neighbours have either sign."""

from __future__ import annotations

import numpy as np

from sins_ukf_core import quaternion as quat
from sins_ukf_ros.bags.truth import TruthTrack

MAX_GAP_NS = 50_000_000


def reference_at(track: TruthTrack, t_ns: int):
    """The interpolation component by component, as sins_ukf_ros/bags/truth.py had it (commit 5cbf989)."""
    t = track.t_ns
    k = int(np.searchsorted(t, t_ns))
    if k < len(t) and t[k] == t_ns:
        return track.position[k], track.q[k], track.linear[k], track.angular[k]
    if k == 0 or k == len(t) or t[k] - t[k - 1] > MAX_GAP_NS:
        return None
    a = (t_ns - t[k - 1]) / (t[k] - t[k - 1])
    q0, q1 = track.q[k - 1], track.q[k]
    if np.dot(q0, q1) < 0.0:
        q1 = -q1
    def lerp(x):
        return (1.0 - a) * x[k - 1] + a * x[k]
    q = quat.normalize((1.0 - a) * q0 + a * q1)
    return lerp(track.position), q, lerp(track.linear), lerp(track.angular)


def random_track(n: int = 300) -> TruthTrack:
    rng = np.random.default_rng(7)
    steps = rng.integers(1_000_000, 30_000_000, n)
    steps[n // 2] = 2 * MAX_GAP_NS  # one gap: no truth inside it
    t = np.cumsum(steps).astype(np.int64)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)  # random signs: about half the neighbours flip
    rows = np.concatenate((rng.normal(size=(n, 3)) * 1e6, q, rng.normal(size=(n, 6)) * 10.0), axis=1)
    return TruthTrack(t, rows[:, 0:3], rows[:, 3:7], rows[:, 7:10], rows[:, 10:13])


def test_interpolation_is_bit_for_bit_the_per_component_one() -> None:
    track = random_track()
    rng = np.random.default_rng(8)
    stamps = np.concatenate((rng.integers(track.t_ns[0] - 10**8, track.t_ns[-1] + 10**8, 3000),
                             track.t_ns[::7]))
    flipped = compared = nothing = 0
    for t_ns in stamps.tolist():
        got, want = track.at(t_ns, MAX_GAP_NS), reference_at(track, t_ns)
        if want is None:
            assert got is None
            nothing += 1
            continue
        compared += 1
        for g, w in zip(got, want, strict=True):
            assert g.shape == w.shape
            assert g.tobytes() == w.tobytes()
        k = int(np.searchsorted(track.t_ns, t_ns))
        flipped += int(track.t_ns[k] != t_ns and np.dot(track.q[k - 1], track.q[k]) < 0.0)
    assert compared > 2500 and nothing > 50 and flipped > 500  # every branch taken, many times
