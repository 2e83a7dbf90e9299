"""What ``process_bag`` reads from the estimator node's parameter file (:func:`load_node_setup`):
the file the node itself is started with, through the same loader and specifications
(:mod:`sins_ukf_ros.params`), so an offline run is configured exactly like the node
(``record_sim`` reads the replay node's with :func:`~sins_ukf_ros.params.load_replay_file`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from sins_ukf_core.config import EstimatorConfig
from sins_ukf_core.parameters import ConfigError
from sins_ukf_ros import inputs
from sins_ukf_ros.params import NodeOptions, load_estimator_file


@dataclass(frozen=True)
class NodeSetup:
    """What the estimator node takes from its parameter file (see ``EstimatorNode.__init__``)."""

    config: EstimatorConfig
    options: NodeOptions

    @property
    def world_frame(self) -> str:
        return self.options.world_frame

    @property
    def base_link_frame(self) -> str:
        return self.options.base_link_frame


def load_node_setup(path: str | Path, section: str = "estimator") -> NodeSetup:
    """The estimator config and the node's options from the node's parameter file (its
    ``/**`` key, a key for a node named ``section``, the file's one node of another name, or a
    flat mapping). Raises ``ConfigError`` naming the file and the parameter (an input instance's
    kind and its settings checked by the registry, :func:`sins_ukf_ros.inputs.instances`)."""
    config, options = load_estimator_file(path, section)
    try:
        inputs.instances(options)
    except ConfigError as error:
        raise ConfigError(f"{path}: {error}") from None
    if options.mounting_source != "parameters":
        # The bag tools read no /tf_static: a run that waited for it would step nothing.
        raise ConfigError(f"{path}: mounting_source {options.mounting_source}: the bag tools take the "
                          "IMU's mounting from imu_rotation_rpy_deg and imu_lever_arm_m (mounting_source "
                          "parameters, with the values the robot's /tf_static gives)")
    return NodeSetup(config, options)
