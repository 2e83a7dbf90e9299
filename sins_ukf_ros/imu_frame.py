"""The IMU's ``header.frame_id`` as the estimator runner takes it: :class:`FrameLatch`.

The readings' axes are the frame's, so one stream of IMU messages has one frame: the configured
``imu_frame_id``, or the first message's, latched. A message in another frame is refused
(``frame_id_changed``). Latched on one message, the first, a stray first message (another
driver's, a test publisher's on the same topic) would refuse every later message of the real
IMU for ever: so where no frame is configured and the latched frame has had fewer than
:data:`RELATCH_MESSAGES` messages in all (a stray's, not a stream's), that many in a row in one
other frame, none in the latched one among them, re-latch to that frame, and the runner starts
the filter again from the last of them (counted ``imu_frame_relatched``). A frame that has had a
stream's worth is kept whatever comes after (a converged filter is not reset because its IMU fell
silent while another publisher spoke); two IMUs interleaved on one topic keep the first frame;
a configured frame is never re-latched.
"""

from __future__ import annotations

from enum import Enum

RELATCH_MESSAGES = 100
"""Messages in a row in one other frame that re-latch an unconfigured frame: 0.5 s at 200 Hz, 0.12 s
at 819.2 Hz; a stray message or a short burst from another publisher refused, a stream taken."""


class Verdict(Enum):
    """What :meth:`FrameLatch.admit` says of a message's frame."""

    SAME = "same"
    """The latched frame (or the first message's, now latched)."""
    OTHER = "other"
    """Another frame: refused (``frame_id_changed``)."""
    RELATCHED = "relatched"
    """The frame of :data:`RELATCH_MESSAGES` messages in a row, now latched: the filter restarts."""


class FrameLatch:
    """The frame the runner's IMU messages are in (the module docstring); ``configured``: the
    ``imu_frame_id`` parameter (empty: the first message's)."""

    def __init__(self, configured: str = "") -> None:
        self.configured = configured or None
        self.frame_id: str | None = self.configured
        self._other: str | None = None  # the other frame of the current run of messages
        self._run = 0  # messages in a row in that frame
        self._latched = 0  # messages in the latched frame

    def admit(self, frame_id: str) -> Verdict:
        """The verdict on a message in ``frame_id`` (latching the first)."""
        if self.frame_id is None or frame_id == self.frame_id:
            self.frame_id, self._other, self._run = frame_id, None, 0
            self._latched += 1
            return Verdict.SAME
        if self.configured is not None or self._latched >= RELATCH_MESSAGES:
            return Verdict.OTHER
        self._run = self._run + 1 if frame_id == self._other else 1
        self._other = frame_id
        if self._run < RELATCH_MESSAGES:
            return Verdict.OTHER
        self.frame_id, self._other, self._run, self._latched = frame_id, None, 0, self._run
        return Verdict.RELATCHED
