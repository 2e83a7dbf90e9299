"""What both nodes do with their parameter overrides: refuse the names they never declared.

rclpy ignores an override (``--params-file``, ``-p``, ``parameter_overrides``) that the node
does not declare, so a typo in a parameter file would run with the default, silently.
"""

from __future__ import annotations

from typing import Any

IMPLICIT_PARAMETERS = ("use_sim_time", "start_type_description_service")
"""Parameters rclpy declares itself on every node."""


def undeclared_overrides(node: Any) -> list[str]:
    """Names given to the rclpy ``node`` as overrides that it never declared (sorted).

    Call after the node has declared its parameters. Reads rclpy's
    ``Node._parameter_overrides`` (Jazzy has no public accessor); ``qos_overrides.*`` are left
    to rclpy."""
    overrides = getattr(node, "_parameter_overrides", {}) or {}
    return sorted(name for name in overrides
                  if not node.has_parameter(name) and name not in IMPLICIT_PARAMETERS
                  and not name.startswith("qos_overrides."))


def refuse_undeclared_overrides(node: Any, program: str, parameter_file: str) -> None:
    """End start-up (``SystemExit``) naming the overrides ``node`` never declared, if any, and the
    ``parameter_file`` that lists the parameters of ``program``."""
    unknown = undeclared_overrides(node)
    if unknown:
        raise SystemExit(f"{program}: unknown parameter(s): {', '.join(unknown)} (a typo? see "
                         f"{parameter_file} for the parameters)")
