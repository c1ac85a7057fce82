"""ament_python package deadzone_es_ros (also a plain pip-installable Python package)."""

from glob import glob

from setuptools import find_packages, setup

package_name = "deadzone_es_ros"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["tests"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools", "numpy", "scipy", "control", "pyyaml", "matplotlib", "mcap",
                      "mcap-ros2-support"],
    zip_safe=True,
    maintainer="deadzone_es_ros developers",
    maintainer_email="dev@deadzone-es-ros.invalid",
    description="Online dead-zone compensation for a balancing robot by discrete-time extremum seeking",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "deadzone-es = deadzone_es_ros.cli:main",
            "plant = deadzone_es_ros.nodes.plant:main",
            "controller = deadzone_es_ros.nodes.controller:main",
            "extremum_seeker = deadzone_es_ros.nodes.extremum_seeker:main",
            "recorder = deadzone_es_ros.nodes.recorder:main",
        ],
    },
)
