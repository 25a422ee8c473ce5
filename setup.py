"""formation-guidance: spacecraft formation guidance for ROS 2 Jazzy (ament_python)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "formation_guidance"

ROS = [
    "ros-jazzy-rclpy[fastrtps]",
    "ros-jazzy-common-interfaces",
    "ros-jazzy-std-srvs",
    "ros-jazzy-lifecycle-msgs",  # managed nodes (rclpy.lifecycle) and their clients
]
# Optional: the compiled Taylor propagator kernel (formation_guidance/taylor_kernel.py).
FAST = ["heyoka>=7.0"]
# Optional: `formation campaign` (Parquet results, Dask executor).
CAMPAIGN = ["pyarrow>=15", "dask[distributed]>=2024.1"]
TEST = [
    "pytest>=8",
    "hypothesis>=6.100",
    "ruff>=0.6",
    "mcap-ros2-support>=0.5",
    "rosbags>=0.10",
    # colcon build of the package in a workspace (test/test_colcon.py, docs/colcon.md)
    "colcon-common-extensions>=0.3",
    "colcon-ros>=0.5",
    "ros-jazzy-ament-package>=0.16",
]

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=["formation_guidance*", "formation_sim*", "msgs_py*"]),
    package_data={"formation_guidance": ["scenarios/*.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/scenarios", glob("formation_guidance/scenarios/*.yaml")),
        (f"share/{PACKAGE}/config", glob("config/*.params.yaml")),
    ],
    python_requires=">=3.11,<3.13",
    install_requires=[
        "numpy>=1.26",
        "scipy>=1.11",
        "pyyaml>=6",
        "mcap>=1.1",
        "mcap-ros2-support>=0.5",
        "zstandard>=0.22",
        "matplotlib>=3.8",
        "threadpoolctl>=3",
    ],
    extras_require={
        "ros": ROS,
        "fast": FAST,
        "campaign": CAMPAIGN,
        "test": ROS + TEST + FAST + CAMPAIGN,
    },
    zip_safe=True,
    maintainer="formation-guidance developers",
    maintainer_email="dev@formation-guidance.invalid",
    description="Spacecraft formation guidance: J2-J6 simulator, STM and Lyapunov methods.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "formation = formation_guidance.cli:main",
            "formation-sim = formation_sim.sim_node:main",
            "formation-guidance = formation_guidance.guidance_node:main",
            "formation-recorder = msgs_py.recorder_node:main",
            "formation-player = msgs_py.player_node:main",
            "formation-viz = formation_guidance.viz_node:main",
        ],
    },
)
