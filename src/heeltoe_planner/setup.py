"""ament_python package heeltoe_planner (builds with colcon, installs with pip)."""

import os
from glob import glob

from setuptools import find_packages, setup

package_name = "heeltoe_planner"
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
    description="heeltoe heel-toe walking planner (thesis ch. 3-4, 6.3-6.5)",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "planner_node = heeltoe_planner.node:main"
        ],
    },
)
