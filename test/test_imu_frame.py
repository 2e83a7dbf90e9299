"""The IMU's frame (sins_ukf_ros/imu_frame.py): latched from the first message, refused in another,
and re-latched, the filter started again, where a stray first message latched it; never where
the frame is configured, never for two IMUs interleaved on one topic."""

from __future__ import annotations

from test_runner import _imu  # the runner's tests' IMU message: at rest, 100 Hz, a frame of choice

from sins_ukf_core.config import EstimatorConfig
from sins_ukf_ros.imu_frame import RELATCH_MESSAGES, FrameLatch, Verdict
from sins_ukf_ros.params import NodeOptions
from sins_ukf_ros.runner import EstimatorRunner


def test_a_stray_first_message_is_relatched_past_and_the_filter_starts_again_in_the_imus_frame():
    runner = EstimatorRunner(EstimatorConfig(), NodeOptions())
    assert runner.process(_imu(0, frame="stray_link")).status == "initialised"
    results = [runner.process(_imu(k, frame="imu_link")) for k in range(1, 1 + RELATCH_MESSAGES + 20)]
    refused = RELATCH_MESSAGES - 1
    assert [r.reason for r in results[:refused]] == ["frame_id_changed"] * refused
    # the run's last message re-latches: the filter, reset, starts from it; every later one is stepped
    assert results[refused].status == "initialised" and runner.frame_id == "imu_link"
    assert all(r.status == "updated" and r.output is not None for r in results[refused + 1:])
    assert runner.counters["imu_frame_relatched"] == 1 and runner.counters["frame_id_changed"] == refused
    assert runner.event_counts()["imu_frame_relatched"] == 1  # process_bag's summary, the fleet's table
    # the stray frame now refused as any other
    assert runner.process(_imu(1 + RELATCH_MESSAGES + 20, frame="stray_link")).reason == "frame_id_changed"


def test_a_configured_frame_is_never_relatched():
    runner = EstimatorRunner(EstimatorConfig(), NodeOptions(imu_frame_id="imu_link"))
    results = [runner.process(_imu(k, frame="other_link")) for k in range(3 * RELATCH_MESSAGES)]
    assert all(r.reason == "frame_id_changed" for r in results)
    assert runner.frame_id == "imu_link" and runner.counters["imu_frame_relatched"] == 0


def test_two_imus_interleaved_keep_the_first_frame():
    latch = FrameLatch()
    verdicts = [latch.admit("a" if k % 2 == 0 else "b") for k in range(4 * RELATCH_MESSAGES)]
    assert latch.frame_id == "a" and Verdict.RELATCHED not in verdicts
    assert verdicts[1::2] == [Verdict.OTHER] * (2 * RELATCH_MESSAGES)


def test_a_short_burst_in_another_frame_is_refused_and_the_latched_frame_goes_on():
    latch = FrameLatch()
    assert latch.admit("a") is Verdict.SAME
    assert [latch.admit("b") for _ in range(RELATCH_MESSAGES - 1)] == [Verdict.OTHER] * (RELATCH_MESSAGES - 1)
    assert latch.admit("a") is Verdict.SAME  # the run broken: counted again from nothing
    assert latch.admit("b") is Verdict.OTHER and latch.frame_id == "a"


def test_a_frame_with_a_streams_worth_of_messages_is_never_relatched():
    """The real IMU fallen silent and another publisher speaking on its topic: a converged filter is
    not reset; every message of the other frame refused, however many."""
    latch = FrameLatch()
    assert all(latch.admit("imu_link") is Verdict.SAME for _ in range(RELATCH_MESSAGES))
    assert all(latch.admit("other_link") is Verdict.OTHER for _ in range(3 * RELATCH_MESSAGES))
    assert latch.frame_id == "imu_link"


def test_a_relatch_keeps_a_pose_set_after_the_stray_and_the_new_frame_then_holds():
    runner = EstimatorRunner(EstimatorConfig(), NodeOptions())
    runner.process(_imu(0, frame="stray_link"))
    runner.set_pose([100.0, 200.0, 3.0], [1.0, 0.0, 0.0, 0.0])
    for k in range(1, 1 + RELATCH_MESSAGES):
        runner.process(_imu(k, frame="imu_link"))
    assert runner.counters["imu_frame_relatched"] == 1 and runner.estimator.initialised
    solution = runner.estimator.solution()
    assert abs(solution.p_n[0] - 100.0) < 1e-6 and abs(solution.p_n[1] - 200.0) < 1e-6, solution.p_n
    # the new frame is a stream's now: a stray run after it is refused, never re-latched
    later = range(1 + RELATCH_MESSAGES, 1 + 3 * RELATCH_MESSAGES)
    assert all(runner.process(_imu(k, frame="stray_link")).reason == "frame_id_changed" for k in later)
    assert runner.counters["imu_frame_relatched"] == 1
