"""What ``process_bag`` keeps per message, kept small for long recordings (docs/smoother.md, "Memory
and disk": an hour at 200 Hz): the error rows in one growing array, the truth's raw messages let go
once copied into the output bag."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from sins_ukf_ros.bags import process as process_module
from sins_ukf_ros.bags.report import Rows


def test_rows_are_the_rows_appended_across_growth() -> None:
    """2500 rows cross the first capacity (1024) twice; the array, a row, the length and the truth
    value are those of the list of arrays it replaces."""
    rng = np.random.default_rng(3)
    appended = [rng.normal(size=3) for _ in range(2500)]
    rows = Rows(3)
    assert not rows and np.array(rows).shape == (0, 3)
    for row in appended:
        rows.append(row)
    assert rows and len(rows) == 2500
    np.testing.assert_array_equal(np.array(rows), np.array(appended))
    np.testing.assert_array_equal(rows[1500], appended[1500])
    np.testing.assert_array_equal(np.array(rows)[[7, 2048], :2], np.array(appended)[[7, 2048], :2])
    np.testing.assert_array_equal(np.square(rows), np.square(np.array(appended)))
    copy = np.array(rows)
    copy[0] = 0.0
    np.testing.assert_array_equal(rows[0], appended[0])  # np.array(rows) is a copy


def test_a_truth_message_is_let_go_once_copied(monkeypatch: pytest.MonkeyPatch) -> None:
    """``copy_truth_until`` copies the messages received up to its time, in receive order, and
    keeps none of them after; the later ones stay, and go at the next call."""
    copied = []
    monkeypatch.setattr(process_module, "copy_truth_message",
                        lambda bag, out, topic, message: copied.append(message))
    messages = [("conn", t_ns, b"raw%d" % t_ns) for t_ns in (10, 20, 30, 40)]
    writer = SimpleNamespace(_truth=SimpleNamespace(messages=list(messages)), _truth_copied=0,
                             _next_truth_ns=-float("inf"), _bag=None, _out=None, _truth_topic="topic")
    process_module._AnswerWriter.copy_truth_until(writer, 25)
    assert copied == messages[:2]
    assert writer._truth.messages == [None, None, *messages[2:]]
    process_module._AnswerWriter.copy_truth_until(writer, 29)  # before the next one: nothing
    assert copied == messages[:2]
    process_module._AnswerWriter.copy_truth_until(writer, 30)  # received at 30: copied at 30
    assert copied == messages[:3]
    process_module._AnswerWriter.copy_truth_until(writer, float("inf"))
    assert copied == messages and writer._truth.messages == [None] * 4
