"""What the filter's state holds, and where: named blocks, their slices in the state and in the
error coordinates the covariance lives in.

A layout is a list of named :class:`Block` s and an attitude treatment. It is built once (the
strapdown ones by :func:`strapdown_layout`, cached) and then read like a record, in the manner
of ukfm's ``STATE(Rot, v, p)``: ``layout.state.q_eb`` is the slice of the attitude quaternion in
a state vector ``x``, ``layout.error.q_eb`` the slice of its error in an error vector ``dx`` and
in the covariance. The slices are plain ``slice`` objects, precomputed: indexing with them costs
what indexing with numbers does.

The IMU-as-measurement layouts (the paper's 16- and 28-state filters), ``x`` of shape
``(..., n_x)``:

=======  =====  ===========  ===============================================  =====
block    state  error (m.)   meaning                                          unit
=======  =====  ===========  ===============================================  =====
r_e      0:3    0:3          position, ECEF                                   m
v_e      3:6    3:6          velocity relative to the Earth, ECEF axes        m/s
q_eb     6:10   6:9          attitude, body to ECEF (Hamilton, scalar first)  -
f_b      10:13  9:12         specific force, body axes                        m/s^2
w_ib_b   13:16  12:15        angular rate of the body relative to inertial    rad/s
s_a      16:19  15:18        accelerometer scale-factor errors (28 states)    -
s_g      19:22  18:21        gyro scale-factor errors (28 states)             -
b_a      22:25  21:24        accelerometer biases (28 states)                 m/s^2
b_g      25:28  24:27        gyro biases (28 states)                          rad/s
=======  =====  ===========  ===============================================  =====

The IMU-as-input layouts (15 and 21 error states; the scale factors only in 21, the biases and
the carried blocks then 6 components later, as in the 28-state layout):

=========  =====  ===========  ===============================================  =========
block      state  error (m.)   meaning (21 states)                              unit
=========  =====  ===========  ===============================================  =========
r_e        0:3    0:3          position, ECEF                                   m
v_e        3:6    3:6          velocity relative to the Earth, ECEF axes        m/s
q_eb       6:10   6:9          attitude, body to ECEF (Hamilton, scalar first)  -
s_a        10:13  9:12         accelerometer scale-factor errors                -
s_g        13:16  12:15        gyro scale-factor errors                         -
b_a        16:19  15:18        accelerometer biases                             m/s^2
b_g        19:22  18:21        gyro biases                                      rad/s
accel_b    22:25  -            last accelerometer reading, body axes (carried)  m/s^2
gyro_b     25:28  -            last gyro reading, body axes (carried)           rad/s
accel_var  28:31  -            its noise variance per axis (carried)            m^2/s^4
gyro_var   31:34  -            its noise variance per axis (carried)            rad^2/s^2
=========  =====  ===========  ===============================================  =========

Calibration states (opt-in, :mod:`sins_ukf_core.calibration`) sit between ``b_g`` and ``accel_b``:
their error components are appended to the 15 or 21 (``wheel_velocity.scale`` at 21 of a 21-state
filter, and so on, in the order :func:`~sins_ukf_core.calibration.calibrations_of` gives), the
carried blocks move back by their size in the state, and the group ``calibration`` names the run.

"error (m.)" is the ``multiplicative`` treatment's, where the attitude error is a rotation vector
``dtheta_b`` of 3 components; in the ``additive`` one the error coordinates are the state's own
but for the carried blocks (the quaternion's 4 components). Carried blocks are not estimated:
the input formulation's last reading, which starts its next interval, and its noise. Groups name
a run of consecutive blocks: ``measured`` (``f_b`` to ``w_ib_b``, what the IMU reads),
``sensor_errors`` (``s_a`` or ``b_a`` to ``b_g``), ``reading`` (``accel_b``, ``gyro_b``) and
``reading_variance``. :func:`output_layout` is what the solution reports, the same for both
formulations: ``[r_e, v_e, q_eb, f_b, w_ib_b]`` then the sensor errors.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np

ATTITUDE_TREATMENTS = ("multiplicative", "additive")
"""How the attitude error is parametrised (see :mod:`sins_ukf_core.mechanization.common`)."""


@dataclass(frozen=True)
class Block:
    """One named part of the state: ``size`` components of ``meaning`` in ``unit``."""

    name: str
    size: int
    meaning: str
    unit: str
    rotation: bool = False
    """A unit quaternion: its error is a 3-component rotation vector in the multiplicative
    treatment, its own 4 components in the additive one."""
    carried: bool = False
    """Carried along, not estimated: no error components, no covariance (the last IMU reading the
    input formulation integrated, which the next interval starts from)."""

    def error_size(self, attitude: str) -> int:
        """Components of this block in the error coordinates of ``attitude``."""
        if self.carried:
            return 0
        return 3 if self.rotation and attitude == "multiplicative" else self.size


POSITION = Block("r_e", 3, "position, ECEF", "m")
VELOCITY = Block("v_e", 3, "velocity relative to the Earth, ECEF axes", "m/s")
ATTITUDE = Block("q_eb", 4, "attitude, body to ECEF (Hamilton, scalar first)", "-", rotation=True)
SPECIFIC_FORCE = Block("f_b", 3, "specific force, body axes", "m/s^2")
ANGULAR_RATE = Block("w_ib_b", 3, "angular rate of the body relative to inertial space, body axes", "rad/s")
ACCEL_SCALE_FACTOR = Block("s_a", 3, "accelerometer scale-factor errors", "-")
GYRO_SCALE_FACTOR = Block("s_g", 3, "gyro scale-factor errors", "-")
ACCEL_BIAS = Block("b_a", 3, "accelerometer biases", "m/s^2")
GYRO_BIAS = Block("b_g", 3, "gyro biases", "rad/s")
ACCEL_READING = Block("accel_b", 3, "last accelerometer reading, body axes (carried)", "m/s^2", carried=True)
GYRO_READING = Block("gyro_b", 3, "last gyro reading, body axes (carried)", "rad/s", carried=True)
ACCEL_VARIANCE = Block("accel_var", 3, "its noise variance per axis (carried)", "m^2/s^4", carried=True)
GYRO_VARIANCE = Block("gyro_var", 3, "its noise variance per axis (carried)", "rad^2/s^2", carried=True)

_NAVIGATION = (POSITION, VELOCITY, ATTITUDE)
_SCALE_FACTORS = (ACCEL_SCALE_FACTOR, GYRO_SCALE_FACTOR)
_BIASES = (ACCEL_BIAS, GYRO_BIAS)
_CARRIED_READING = (ACCEL_READING, GYRO_READING, ACCEL_VARIANCE, GYRO_VARIANCE)
STRAPDOWN_BLOCKS: Mapping[int, tuple[Block, ...]] = {
    16: _NAVIGATION + (SPECIFIC_FORCE, ANGULAR_RATE),
    28: _NAVIGATION + (SPECIFIC_FORCE, ANGULAR_RATE) + _SCALE_FACTORS + _BIASES,
    15: _NAVIGATION + _BIASES + _CARRIED_READING,
    21: _NAVIGATION + _SCALE_FACTORS + _BIASES + _CARRIED_READING,
}
"""The strapdown filters' states, by their count (the paper's count of state components for the
IMU-as-measurement filters, 16 and 28; the error-state count for the IMU-as-input ones, 15 and
21, as navigation texts count them)."""
STATE_SIZES = tuple(sorted(STRAPDOWN_BLOCKS))
STATES_BY_IMU_ROLE: Mapping[str, tuple[int, ...]] = {"measurement": (16, 28), "input": (15, 21)}
"""Which counts each formulation has: the readings as measurements of ``f_b``, ``w_ib_b`` states
(without or with sensor errors), or as the input of the mechanization (biases, or biases and scale
factors)."""
IMU_ROLES = tuple(STATES_BY_IMU_ROLE)


def imu_role_of(states: int) -> str:
    """The formulation a state count belongs to (:data:`STATES_BY_IMU_ROLE`); ``ValueError`` for
    a count of none."""
    for role, counts in STATES_BY_IMU_ROLE.items():
        if states in counts:
            return role
    known = "; ".join(f"imu_role {role}: {' or '.join(map(str, counts))}"
                      for role, counts in STATES_BY_IMU_ROLE.items())
    raise ValueError(f"states: {states!r} is a count of no imu_role ({known})")


class Slices:
    """Read-only named slices into one kind of vector: ``slices.q_eb`` is a ``slice``.

    One attribute per block and per group; ``slices["q_eb"]`` and ``"q_eb" in slices`` for a
    name held in a variable.
    """

    def __init__(self, by_name: Mapping[str, slice]) -> None:
        self.__dict__.update(by_name)

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError(f"a layout's slices are read-only ({name})")

    def __getitem__(self, name: str) -> slice:
        return self.__dict__[name]

    def __contains__(self, name: str) -> bool:
        return name in self.__dict__

    def __repr__(self) -> str:
        return "Slices(" + ", ".join(f"{n}={s.start}:{s.stop}" for n, s in self.__dict__.items()) + ")"


def _consecutive(sizes: Iterable[tuple[str, int]]) -> dict[str, slice]:
    out, start = {}, 0
    for name, size in sizes:
        out[name] = slice(start, start + size)
        start += size
    return out


@dataclass(frozen=True)
class StateLayout:
    """The blocks of a state in order, under one attitude treatment.

    ``groups`` are ``(name, first block, last block)``: a name for the run of blocks from
    ``first`` to ``last``, with a slice like a block's. Derived (not arguments): ``state`` and
    ``error``, the :class:`Slices` of every block and group in the state ``(..., state_dim)``
    and in the error coordinates ``(..., error_dim)``.
    """

    blocks: tuple[Block, ...]
    attitude: str
    groups: tuple[tuple[str, str, str], ...] = ()
    state: Slices = field(init=False, repr=False, compare=False)
    error: Slices = field(init=False, repr=False, compare=False)
    state_dim: int = field(init=False)
    error_dim: int = field(init=False)

    def __post_init__(self) -> None:
        if self.attitude not in ATTITUDE_TREATMENTS:
            raise ValueError(f"attitude must be one of {ATTITUDE_TREATMENTS}, got {self.attitude!r}")
        names = [b.name for b in self.blocks]
        if len(set(names)) != len(names):
            raise ValueError(f"block names repeat: {names}")
        state = _consecutive((b.name, b.size) for b in self.blocks)
        error = _consecutive((b.name, b.error_size(self.attitude)) for b in self.blocks)
        for group, first, last in self.groups:
            ordered = first in names and last in names and names.index(first) <= names.index(last)
            if group in state or not ordered:
                raise ValueError(f"group {group!r} needs a name of its own and blocks {first!r} to {last!r}")
            state[group] = slice(state[first].start, state[last].stop)
            error[group] = slice(error[first].start, error[last].stop)
        # Frozen: the derived fields are set once, here.
        object.__setattr__(self, "state", Slices(state))
        object.__setattr__(self, "error", Slices(error))
        object.__setattr__(self, "state_dim", sum(b.size for b in self.blocks))
        object.__setattr__(self, "error_dim", sum(b.error_size(self.attitude) for b in self.blocks))

    def __contains__(self, name: str) -> bool:
        """Whether the layout has a block or group of that name."""
        return name in self.state

    def vector_scatter(self) -> np.ndarray:
        """``(error_dim, state_dim)`` ones from every non-rotation block's error components to its
        state components, zeros elsewhere: ``x + dx @ S`` moves each vector block of ``x`` by its
        error, leaving the rotation's state components as they are (to be composed)."""
        scatter = np.zeros((self.error_dim, self.state_dim))
        for b in self.blocks:
            if not (b.rotation or b.carried):
                scatter[self.error[b.name], self.state[b.name]] = np.eye(b.size)
        return scatter

    def estimated_scatter(self) -> np.ndarray:
        """``(error_dim, state_dim)`` ones from every estimated block's error components to its state
        components (the additive treatment's whole map: its errors are the state's own components
        but for the carried blocks, which have none)."""
        if self.attitude != "additive":
            raise ValueError("estimated_scatter is the additive treatment's map")
        scatter = np.zeros((self.error_dim, self.state_dim))
        for b in self.blocks:
            if not b.carried:
                scatter[self.error[b.name], self.state[b.name]] = np.eye(b.size)
        return scatter


@functools.cache
def strapdown_layout(states: int, attitude: str, calibration: tuple[Block, ...] = ()) -> StateLayout:
    """The layout of a strapdown filter by its count (the tables in the module docstring), with the
    ``calibration`` blocks (:mod:`sins_ukf_core.calibration`; IMU-as-input counts only) after the
    sensor errors and before the carried blocks: their error components follow the sensor errors'
    (15 or 21 on), and every estimated block is one run in the state as in the error coordinates
    (the compiled step reads them so), the layout without calibration unchanged."""
    blocks = STRAPDOWN_BLOCKS[states]
    if calibration:
        if imu_role_of(states) != "input":
            raise ValueError("calibration states: imu_role input (15 or 21 states) only")
        carried = next(i for i, b in enumerate(blocks) if b.carried)
        blocks = blocks[:carried] + tuple(calibration) + blocks[carried:]
    names = [b.name for b in blocks]
    groups = []
    if "f_b" in names:
        groups.append(("measured", "f_b", "w_ib_b"))
    if "b_g" in names:
        groups.append(("sensor_errors", "s_a" if "s_a" in names else "b_a", "b_g"))
    if "accel_b" in names:
        groups += [("reading", "accel_b", "gyro_b"), ("reading_variance", "accel_var", "gyro_var")]
    if calibration:
        groups.append(("calibration", calibration[0].name, calibration[-1].name))
    return StateLayout(blocks, attitude, tuple(groups))


@functools.cache
def output_layout(states: int) -> StateLayout:
    """The layout of the solution a filter reports (:class:`~sins_ukf_core.solution.NavSolution`),
    multiplicative error coordinates: ``[r_e, v_e, q_eb, f_b, w_ib_b]`` then the sensor errors
    the filter has. The IMU-as-measurement filters report their own state; an IMU-as-input one
    reports its last reading corrected by its sensor-error estimates as ``f_b``, ``w_ib_b``."""
    if imu_role_of(states) == "measurement":
        return strapdown_layout(states, "multiplicative")
    sensor = tuple(b for b in STRAPDOWN_BLOCKS[states] if b in _SCALE_FACTORS + _BIASES)
    groups = [("measured", "f_b", "w_ib_b"), ("sensor_errors", sensor[0].name, "b_g")]
    return StateLayout(_NAVIGATION + (SPECIFIC_FORCE, ANGULAR_RATE) + sensor, "multiplicative", tuple(groups))
