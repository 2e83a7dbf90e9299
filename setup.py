"""ament_python package ``sins_ukf_ros``: installs ``sins_ukf_core`` and ``sins_ukf_ros``.

The ROS client libraries are not listed in ``install_requires``: on a ROS system they
come from the distribution, and in a plain venv from ``requirements-ros.txt``.
"""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "sins_ukf_ros"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=["sins_ukf_core", "sins_ukf_core.*", "sins_ukf_ros", "sins_ukf_ros.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/params", sorted(glob("params/*.yaml"))),
        (f"share/{PACKAGE}/launch", sorted(glob("launch/*.launch.py"))),
        (f"share/{PACKAGE}/rviz", sorted(glob("rviz/*.rviz"))),
    ],
    install_requires=["setuptools", "numpy", "scipy", "pyyaml"],
    zip_safe=True,
    maintainer="sins_ukf maintainers",
    maintainer_email="maintainers@sins-ukf.invalid",
    description="Quaternion sigma-point INS filter (16/28 states) for MEMS IMUs, ROS 2 nodes and study.",
    license="BSD-3-Clause",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "demo = sins_ukf_ros.demo:main",
            "sins-ukf-study = sins_ukf_core.study.cli:main",
            "estimator = sins_ukf_ros.estimator_node:main",
            "replay = sins_ukf_ros.replay_node:main",
            "process_bag = sins_ukf_ros.process_bag:main",
            "sins-ukf-fleet = sins_ukf_ros.fleet:main",
            "record_sim = sins_ukf_ros.record_sim:main",
            "sins-ukf-allan = sins_ukf_ros.allan:main",
        ],
    },
)
