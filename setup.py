"""ament_python package deadzone_es_ros (also a plain pip-installable Python package).

colcon installs it with `setup.py egg_info build install --prefix P
--single-version-externally-managed`: the data_files below put the ament index marker, package.xml
and the parameter files under P/share/, and setup.cfg sends the console scripts to
P/lib/deadzone_es_ros/ for `ros2 run`. pip writes the same console scripts to the environment's
bin/ instead (see setup.cfg).
"""

from glob import glob

from setuptools import find_packages, setup

package_name = "deadzone_es_ros"

setup(
    name=package_name,
    version="0.1.0",  # keep equal to package.xml <version> and deadzone_es_ros.__version__
    packages=find_packages(exclude=["tests", "tests.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", sorted(glob("config/*.yaml"))),
    ],
    # rclpy and the ROS message packages come from ROS 2 Jazzy (package.xml exec_depend) or from the
    # ros-jazzy-* wheels in requirements.txt; they are not PyPI dependencies of this distribution.
    install_requires=["setuptools", "numpy", "scipy", "control", "pyyaml", "matplotlib", "mcap",
                      "mcap-ros2-support", "rosbags"],
    python_requires=">=3.10",
    zip_safe=True,
    maintainer="deadzone_es_ros developers",
    maintainer_email="dev@deadzone-es-ros.invalid",
    description="Online dead-zone compensation for a balancing robot by discrete-time "
                "extremum seeking",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "deadzone-es = deadzone_es_ros.cli:main",
            "plant = deadzone_es_ros.ros.entry:plant",
            "controller = deadzone_es_ros.ros.entry:controller",
            "extremum_seeker = deadzone_es_ros.ros.entry:extremum_seeker",
            "recorder = deadzone_es_ros.ros.entry:recorder",
        ],
    },
)
