"""Parameters specified once: each family of them is one dataclass, and each field says it all.

A family (the filter's :class:`~sins_ukf_core.config.EstimatorConfig`, the estimator node's and
the replay node's options in :mod:`sins_ukf_ros.params`) is a frozen dataclass deriving from
:class:`ParameterSet` whose fields are declared with :func:`parameter`: name (with its unit in
it, ``max_gap_s``), default, one-line description, range or choices, and when a change takes
effect. Everything else is derived from that one table:

- validation and coercion: a parameter set is checked when it is built (``__post_init__``), so
  one that exists is valid, and a change (``replace``) is checked once, where it is made;
- loading from a mapping (a YAML file's ``ros__parameters``, ROS parameter values): unknown
  names are refused with the known ones listed, never silently defaulted;
- the ROS declarations and descriptors (type, range, read-only), in :mod:`sins_ukf_ros.params`;
- the manual: the comment above each parameter in the shipped YAML files (:meth:`Spec.manual`),
  which a test compares with the files.

Values are plain Python: ``bool``, ``int``, ``float``, ``str`` or a list of floats (the ROS
parameter types). An ``int`` is accepted for a ``float`` (YAML writes ``1`` for ``1.0``), a
whole ``float`` for an ``int``, a tuple for a list.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
import textwrap
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, ClassVar

import yaml

WHEN = ("runtime", "reset", "startup")
"""When a change takes effect: at once (``ros2 param set``), at the next reset of the filter
(accepted at run time, applied by the ``reset`` service), or only at start-up (read-only)."""
_WHEN_TEXT = {"runtime": "Changes at run time.", "reset": "Set at run time: takes effect at the next reset.",
              "startup": "Read-only (start-up only)."}


class ConfigError(ValueError):
    """A parameter value is unknown, of the wrong type or out of range; the message names it."""


@dataclass(frozen=True)
class Spec:
    """What one parameter is, beside its name and default (see :func:`parameter`)."""

    description: str
    kind: type
    """``bool``, ``int``, ``float``, ``str`` or ``list`` (of floats): from the default."""
    low: float | None = None
    high: float | None = None
    choices: tuple[Any, ...] | None = None
    length: int | None = None
    """Lists: the number of values."""
    when: str = "reset"
    above_low: bool = False
    """The value must be strictly greater than ``low`` (a rate, a time constant: zero is no value)."""
    default_from: str | None = None
    """The parameter (of the same family, declared before this one) whose value gives this one's
    default (:meth:`ParameterSet.derived_default`): ``imu_profile`` for the IMU's figures. A value
    given explicitly wins."""

    def coerce(self, name: str, value: Any) -> Any:
        """``value`` as this parameter's type, checked; raises :class:`ConfigError` naming ``name``."""
        if self.kind is list:
            if not isinstance(value, list | tuple) or (self.length is not None and len(value) != self.length):
                raise ConfigError(f"{name}: expected a list of {self.length} numbers, got {value!r}")
            return [self._number(name, item, float) for item in value]
        if self.kind is bool:
            if not isinstance(value, bool):
                raise ConfigError(f"{name}: expected a bool, got {value!r}")
            return value
        if self.kind is str:
            if not isinstance(value, str):
                raise ConfigError(f"{name}: expected a str, got {value!r}")
            return self._chosen(name, value)
        return self._chosen(name, self._number(name, value, self.kind))

    def _number(self, name: str, value: Any, kind: type) -> int | float:
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise ConfigError(f"{name}: expected a finite number, got {value!r}")
        if kind is int:
            if not float(value).is_integer():
                raise ConfigError(f"{name}: expected an integer, got {value!r}")
            value = int(value)
        else:
            value = float(value)
        too_low = self.low is not None and (value <= self.low if self.above_low else value < self.low)
        if self.choices is None and (too_low or (self.high is not None and value > self.high)):
            if self.above_low:
                raise ConfigError(f"{name}: {value!r} is outside ({self.low}, {self.high}]")
            if self.high is None:
                raise ConfigError(f"{name}: {value!r} must be >= {_number_text(self.low)}")
            raise ConfigError(f"{name}: {value!r} is outside [{self.low}, {self.high}]")
        return value

    def _chosen(self, name: str, value: Any) -> Any:
        if self.choices is not None and value not in self.choices:
            raise ConfigError(f"{name}: {value!r} is not one of {list(self.choices)}")
        return value

    def manual(self, default: Any) -> str:
        """The parameter's entry in a YAML manual (one paragraph, no comment marks): description,
        range or choices, when it takes effect, default."""
        first = self.description.split(" ", 1)[0]
        # A sentence starts with a capital, unless it starts with a name (frame_id, imu/data, 16:).
        text = self.description[0].upper() + self.description[1:] if first.isalpha() else self.description
        parts = [text + "."]
        if self.choices is not None:
            parts.append(f"One of: {', '.join(str(c) for c in self.choices)}.")
        elif self.kind is list and self.low is not None:
            parts.append(f"{self.length} values, each in [{_number_text(self.low)}, "
                         f"{_number_text(self.high)}].")
        elif self.low is not None and self.high is not None:
            bracket = "(" if self.above_low else "["
            parts.append(f"Range {bracket}{_number_text(self.low)}, {_number_text(self.high)}].")
        elif self.low is not None:
            parts.append(f"At least {_number_text(self.low)}.")
        parts.append(_WHEN_TEXT[self.when])
        if self.default_from is not None:
            parts.append(f"Default from {self.default_from} ({default:.4g} with its default).")
        else:
            parts.append(f"Default {yaml_text(default)}.")
        return " ".join(parts)


def _number_text(value: float | None) -> str:
    return f"{value:g}"


def yaml_text(value: Any) -> str:
    """``value`` as a YAML file of this project writes it (floats with a decimal point)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, list):
        return "[" + ", ".join(yaml_text(v) for v in value) + "]"
    if isinstance(value, float):
        # With a decimal point, mantissa included: PyYAML (YAML 1.1) reads 1e-06 as a string.
        mantissa, e, exponent = repr(value).partition("e")
        return (mantissa if "." in mantissa else mantissa + ".0") + e + exponent
    if isinstance(value, str):
        return value if value else '""'
    return str(value)


def parameter(default: Any, description: str, low: float | None = None, high: float | None = None, *,
              choices: tuple[Any, ...] | None = None, length: int | None = None, when: str = "reset",
              above_low: bool = False, default_from: str | None = None, kind: type | None = None) -> Any:
    """A dataclass field that is a parameter: its default, a one-line description (unit included
    where the name does not say it), range ``[low, high]`` (``(low, high]`` with ``above_low``)
    or ``choices``, ``length`` for a list, and ``when`` (one of :data:`WHEN`) a change takes
    effect. ``default_from``: the default is None and comes from that parameter's value
    (:meth:`ParameterSet.derived_default`); ``kind`` then gives the type."""
    if when not in WHEN:
        raise ValueError(f"when must be one of {WHEN}, not {when!r}")
    if (default is None) != (default_from is not None) or (default is None and kind is None):
        raise ValueError("a default of None needs default_from and kind, and default_from a default of None")
    kind = kind or (list if isinstance(default, list) else type(default))
    spec = Spec(description, kind, low, high, choices, length, when, above_low, default_from)
    if isinstance(default, list):
        frozen = tuple(default)
        return field(default_factory=lambda: list(frozen), metadata={"spec": spec})
    return field(default=default, metadata={"spec": spec})


class RenamedParameterWarning(FutureWarning):
    """A parameter given by its old name (:attr:`ParameterSet.renamed`): taken under its new one."""


class _TakesOldNames(type):
    """A family built with an old name of a renamed parameter (``EstimatorConfig(states=21)``) is
    built with the new one (:func:`current_names`, warned of)."""

    def __call__(cls, *args: Any, **values: Any) -> Any:
        return super().__call__(*args, **current_names(values, (cls,)))  # type: ignore[arg-type]


class ParameterSet(metaclass=_TakesOldNames):
    """Base of a family of parameters (a frozen dataclass of :func:`parameter` fields); an old name
    of a renamed parameter (:attr:`renamed`) is read as the new one, warned of."""

    family: ClassVar[str] = "parameter"
    """How messages name the family: "unknown estimator parameter(s): ..."."""
    renamed: ClassVar[Mapping[str, str]] = {}
    """Old name -> new name of each renamed parameter: a file or a change that still says the old one
    is taken under the new one, with a :class:`RenamedParameterWarning` (:func:`current_names`)."""

    def __post_init__(self) -> None:
        derived = []
        for f in fields(self):  # type: ignore[arg-type]
            spec, value = f.metadata["spec"], getattr(self, f.name)
            if value is None and spec.default_from is not None:
                derived.append((f.name, spec))
            else:
                object.__setattr__(self, f.name, spec.coerce(f.name, value))
        for name, spec in derived:
            source = getattr(self, spec.default_from)
            object.__setattr__(self, name, spec.coerce(name, type(self).derived_default(name, source)))
        # Not a field: which values came from their default_from, so that replace() derives them again.
        object.__setattr__(self, "_derived", frozenset(name for name, _ in derived))
        self.validate()

    def __getattr__(self, name: str) -> Any:
        new = type(self).renamed.get(name)
        if new is None:
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
        warnings.warn(f"{name} is now called {new}", RenamedParameterWarning, stacklevel=2)
        return getattr(self, new)

    @classmethod
    def derived_default(cls, name: str, source: Any) -> Any:
        """The default of parameter ``name`` (one with a ``default_from``) when that parameter's value
        is ``source``; a family with such parameters defines it."""
        raise NotImplementedError(f"{cls.__name__} does not derive {name}")

    @property
    def derived(self) -> frozenset[str]:
        """The parameters whose value was not given and came from their ``default_from``."""
        return self._derived  # type: ignore[attr-defined]

    def validate(self) -> None:
        """Checks that involve several parameters (raise :class:`ConfigError`); each parameter on
        its own is checked when the set is built. None by default."""

    @classmethod
    def specs(cls) -> dict[str, Spec]:
        return {f.name: f.metadata["spec"] for f in fields(cls)}  # type: ignore[arg-type]

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))  # type: ignore[arg-type]

    @classmethod
    def defaults(cls) -> dict[str, Any]:
        return dataclasses.asdict(cls())  # type: ignore[call-overload]

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> Any:
        """Built from ``values`` (those missing keep their defaults); an unknown name is an error
        that lists the known ones."""
        (built,) = split_families(values, (cls,), program=cls.family)
        return built

    def replace(self, **changes: Any) -> Any:
        """A copy with ``changes``, checked (unknown names are an error)."""
        changes = current_names(changes, (type(self),))
        unknown = sorted(set(changes) - set(self.field_names()))
        if unknown:
            raise ConfigError(f"unknown {self.family} parameter(s): {', '.join(unknown)}"
                              f"{nearest_names(unknown, self.field_names())}")
        # A value that came from its default_from follows it (a new imu_profile gives new noises).
        rederived = {name: None for name in self.derived if name not in changes}
        return dataclasses.replace(self, **rederived, **changes)  # type: ignore[type-var]

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)  # type: ignore[call-overload]


def split_families(values: Mapping[str, Any], families: tuple[type[ParameterSet], ...],
                   where: str = "", program: str = "") -> list[Any]:
    """One parameter set of each of ``families`` from one mapping (a node's parameter file holds
    several families); a name in none of them is an error naming it ("unknown ``program``
    parameter(s)"), prefixed by ``where``."""
    prefix = f"{where}: " if where else ""
    values = current_names(values, families, prefix)
    known = {name: family for family in families for name in family.field_names()}
    unknown = sorted(set(values) - set(known))
    if unknown:
        family = f"{program} " if program else ""
        raise ConfigError(f"{prefix}unknown {family}parameter(s): {', '.join(unknown)}"
                          f"{nearest_names(unknown, known)}")
    try:
        return [family(**{k: v for k, v in values.items() if known[k] is family}) for family in families]
    except ConfigError as error:
        raise ConfigError(f"{prefix}{error}") from None


def current_names(values: Mapping[str, Any], families: tuple[type[ParameterSet], ...],
                  prefix: str = "") -> dict[str, Any]:
    """``values`` with each old name of ``families``' renamed parameters (:attr:`ParameterSet.renamed`)
    replaced by its new one, each warned of (:class:`RenamedParameterWarning`); both names given is an
    error (``prefix`` begins its message)."""
    renamed = {old: new for family in families for old, new in family.renamed.items()}
    current = {}
    for name, value in values.items():
        new = renamed.get(name)
        if new is not None:
            if new in values:
                raise ConfigError(f"{prefix}{name} and {new} both given ({name} is {new}'s old name)")
            warnings.warn(f"{prefix}parameter {name} is now called {new}: {name} is taken as {new} and will "
                          "go; rename it", RenamedParameterWarning, stacklevel=3)
        current[name if new is None else new] = value
    return current


def nearest_names(unknown: Sequence[str], known: Iterable[str]) -> str:
    """What to say after a list of unknown parameter names: the nearest known name of each that has
    one (``difflib``'s closest match, similarity at least 0.6), e.g. `` (did you mean max_gap_s for
    max_gap_sec?)``; the empty string if none is near. The whole list of known names (over a hundred,
    2 kB) told a user nothing."""
    known = sorted(known)
    guesses = [f"{close[0]} for {name}" for name in unknown
               if (close := difflib.get_close_matches(name, known, n=1, cutoff=0.6))]
    return f" (did you mean {', '.join(guesses)}?)" if guesses else ""


def manual_comment(text: str, indent: str = "    ", width: int = 100) -> list[str]:
    """``text`` as YAML comment lines at ``indent``, wrapped to ``width`` columns."""
    return textwrap.wrap(text, width=width, initial_indent=indent + "# ", subsequent_indent=indent + "# ",
                         break_long_words=False, break_on_hyphens=False)


# --- parameter files --------------------------------------------------------------------------------
BASE_KEY = "base_file"
"""The key of an overlay: a parameter file that states only what differs from another (its
``base_file``, a path relative to the overlay's own directory); see :func:`load_parameter_mapping`."""


def load_parameter_mapping(path: str | Path, section: str | None = None) -> dict[str, Any]:
    """The parameters of a YAML file: a flat mapping, or one node's ``ros__parameters``.

    An overlay (a file whose parameters hold :data:`BASE_KEY`) gives its base's parameters (read
    the same way, for the same ``section``; a base may be an overlay itself) with its own in
    their place where it sets them, key by key; the key itself is not a parameter and is left out.

    In the ROS form the top-level keys are node names as ROS 2 reads them (rcl's parameter-file
    rules): a fully qualified name (``/ns/estimator``), a bare one (``estimator``: rcl puts it
    in the root namespace), or a pattern with wildcards, ``/**`` for any number of namespace
    levels and ``*`` for one name token (``/**:`` is every node: the convention for a file
    meant for one node whatever it is named or wherever it runs). ``section`` is the node's
    name, fully qualified or bare (bare: the root namespace); every key that matches it
    contributes, later keys overriding earlier ones, as rcl merges them. Without ``section``,
    or when no key matches it (a file written for a node of another name), the file must hold
    exactly one node.
    """
    chain = parameter_file_chain(path)
    merged: dict[str, Any] = {}
    for link in chain:
        merged.update(_file_parameters(link, section))
    merged.pop(BASE_KEY, None)
    return merged


def parameter_file_chain(path: str | Path) -> list[Path]:
    """The files an overlay stands on, its deepest base first and ``path`` last (``[path]`` for a
    file that is no overlay): each one's :data:`BASE_KEY`, resolved relative to the directory of
    the file naming it. Raises ``ConfigError`` on a base that is missing, not a file name, or
    that leads back to a file of the chain."""
    chain = [Path(path)]
    while True:
        bases = [values[BASE_KEY] for values in _sections(chain[0]).values() if BASE_KEY in values]
        if not bases:
            return chain
        base = bases[0]
        if not isinstance(base, str) or not base or any(other != base for other in bases):
            raise ConfigError(f"{chain[0]}: {BASE_KEY}: expected one file name, "
                              f"got {', '.join(map(repr, bases))}")
        base_path = chain[0].parent / base
        if any(base_path.resolve() == link.resolve() for link in chain):
            raise ConfigError(f"{chain[0]}: {BASE_KEY}: {base} leads back to {chain[-1]}")
        chain.insert(0, base_path)


def _sections(path: Path) -> dict[str, dict[str, Any]]:
    """The parameter mappings of a YAML file by node key (``""`` for a flat file)."""
    raw = _read_yaml(path)
    nodes = {k: v["ros__parameters"] for k, v in raw.items()
             if isinstance(v, dict) and "ros__parameters" in v}
    return {k: v for k, v in (nodes or {"": raw}).items() if isinstance(v, dict)}


def _read_yaml(path: Path) -> dict[str, Any]:
    """A YAML file's top-level mapping (``{}`` for an empty file)."""
    try:
        with open(path, encoding="utf-8") as stream:
            raw = yaml.safe_load(stream)
    except OSError as error:
        raise ConfigError(f"{path}: cannot read ({error.strerror})") from None
    except yaml.YAMLError as error:
        raise ConfigError(f"{path}: not valid YAML ({error})") from None
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level")
    return raw


def _file_parameters(path: Path, section: str | None) -> dict[str, Any]:
    """One file's own parameters for the node ``section`` (see :func:`load_parameter_mapping`)."""
    raw = _read_yaml(path)
    nodes = {k: v for k, v in raw.items() if isinstance(v, dict) and "ros__parameters" in v}
    if not nodes:
        return raw
    matching = [key for key in nodes if section is not None and node_name_matches(key, section)]
    if not matching:
        if len(nodes) != 1:
            wanted = f"no node {section!r}" if section is not None else "several nodes"
            raise ConfigError(f"{path}: {wanted} (has {', '.join(nodes)}); name one")
        matching = list(nodes)
    merged: dict[str, Any] = {}
    for key in matching:
        merged.update(nodes[key]["ros__parameters"] or {})
    return merged


def node_name_matches(pattern: str, node: str) -> bool:
    """Whether a parameter file's node key ``pattern`` applies to the node ``node`` (fully
    qualified, or bare for the root namespace), by rcl's rules: ``/**`` stands for any number of
    ``/token`` levels (none included), ``*`` for one token; a key without a leading ``/`` is in
    the root namespace."""
    def qualified(name: str) -> str:
        return name if name.startswith("/") else "/" + name
    regex = ""
    rest = qualified(pattern)
    while rest:
        if rest.startswith("/**"):
            regex, rest = regex + "(/[^/]+)*", rest[3:]
        elif rest[0] == "*":
            regex, rest = regex + "[^/]+", rest[1:]
        else:
            regex, rest = regex + re.escape(rest[0]), rest[1:]
    return re.fullmatch(regex, qualified(node)) is not None
