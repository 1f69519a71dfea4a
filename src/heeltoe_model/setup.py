"""ament_python package heeltoe_model (builds with colcon, installs with pip)."""

import os
from glob import glob

from setuptools import find_packages, setup

package_name = "heeltoe_model"
here = os.path.dirname(os.path.abspath(__file__))
config_dir = os.path.relpath(os.path.join(here, "..", "..", "config"), here)

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", sorted(glob(os.path.join(config_dir, "*.yaml")))),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="heeltoe developers",
    maintainer_email="heeltoe@example.com",
    description="heeltoe robot model, ROS-free: robot description, rotations, kinematics, leg IK, footsteps, walk parameters",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [

        ],
    },
)
