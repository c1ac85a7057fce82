"""ament_python package deadzone_es_ros (also a plain pip-installable Python package).

colcon installs it with `setup.py egg_info build install --prefix P
--single-version-externally-managed`: the data_files below put the ament index marker, package.xml
and the parameter files under P/share/, and setup.cfg sends the console scripts to
P/lib/deadzone_es_ros/ for `ros2 run`. pip writes the same console scripts to the environment's
bin/ instead (see setup.cfg), and a wheel adds launchers for them in lib/deadzone_es_ros/ (below).
"""

import os
from glob import glob

from setuptools import find_packages, setup

package_name = "deadzone_es_ros"

# -- `ros2 run` after a plain `pip install .` ---------------------------------------------------
# pip writes the console scripts into <scripts>/ (bin/), where `ros2 run` does not look; it looks in
# <prefix>/lib/deadzone_es_ros/. A wheel therefore also carries, as data files, one small
# launcher per console script (entry_points below) for lib/deadzone_es_ros/ that execs the console script pip wrote
# (../../bin/<name>, with pip's interpreter in its shebang). Only wheels built by bdist_wheel
# (`pip install .`, `pip wheel .`) carry them (setuptools 68's PEP 660 editable wheel installs no
# data files at all, so `pip install -e .` has neither them nor share/): colcon runs `setup.py install` /
# `setup.py develop`, which put the console scripts themselves into lib/deadzone_es_ros/ (setup.cfg),
# and launchers there would replace them with scripts pointing at a bin/ colcon never fills.
LAUNCHER = """#!/bin/sh
# `ros2 run {package} {name}` launcher, installed by pip (a wheel's data file): it runs the
# console script pip installed beside the environment's python. A colcon build installs the
# console script itself here instead.
script="$(dirname -- "$0")/../../bin/{name}"
if [ ! -x "$script" ]; then
    echo "{name}: the console script $script is missing: reinstall {package} with pip" >&2
    exit 127
fi
exec "$script" "$@"
"""


def _with_launchers(command_class):
    """``command_class`` (bdist_wheel) that adds the lib/deadzone_es_ros/ launchers
    to the data files of the wheel it builds."""

    class WithLaunchers(command_class):
        def run(self):
            build_base = self.get_finalized_command("build").build_base
            directory = os.path.join(build_base, "ros2_run_launchers")
            os.makedirs(directory, exist_ok=True)
            paths = []
            scripts = (self.distribution.entry_points or {}).get("console_scripts", [])
            for name in sorted(entry.split("=")[0].strip() for entry in scripts):
                path = os.path.join(directory, name)
                with open(path, "w", encoding="utf-8") as handle:
                    handle.write(LAUNCHER.format(package=package_name, name=name))
                os.chmod(path, 0o755)
                paths.append(path)
            target = "lib/" + package_name
            if self.distribution.data_files is None:
                self.distribution.data_files = []
            files = self.distribution.data_files      # in place: install_data may hold this list already
            files[:] = [entry for entry in files if entry[0] != target] + [(target, paths)]
            super().run()

    return WithLaunchers


cmdclass = {}
try:                                  # setuptools >= 70.1 has its own bdist_wheel; before, wheel's
    from setuptools.command.bdist_wheel import bdist_wheel
except ImportError:
    try:
        from wheel.bdist_wheel import bdist_wheel
    except ImportError:               # no wheel package: no wheel can be built (colcon needs none)
        bdist_wheel = None
if bdist_wheel is not None:
    cmdclass["bdist_wheel"] = _with_launchers(bdist_wheel)

setup(
    name=package_name,
    version="0.1.0",  # keep equal to package.xml <version> and deadzone_es_ros.__version__
    packages=find_packages(exclude=["tests", "tests.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", sorted(glob("config/*.yaml") + glob("config/*.xml") + glob("config/*.json"))),
    ],
    # rclpy and the ROS message packages come from ROS 2 Jazzy (package.xml exec_depend) or from the
    # ros-jazzy-* wheels in requirements.txt; they are not PyPI dependencies of this distribution.
    install_requires=["setuptools", "numpy", "scipy", "control", "pyyaml", "matplotlib", "mcap",
                      "mcap-ros2-support", "rosbags", "foxglove-sdk"],
    python_requires=">=3.10",
    zip_safe=True,
    maintainer="deadzone_es_ros developers",
    maintainer_email="dev@deadzone-es-ros.invalid",
    description="Online dead-zone compensation for a balancing robot by discrete-time "
                "extremum seeking",
    license="Apache-2.0",
    tests_require=["pytest"],
    cmdclass=cmdclass,
    entry_points={
        "console_scripts": [
            "deadzone-es = deadzone_es_ros.cli:main",
            "plant = deadzone_es_ros.ros.entry:plant",
            "controller = deadzone_es_ros.ros.entry:controller",
            "extremum_seeker = deadzone_es_ros.ros.entry:extremum_seeker",
            "recorder = deadzone_es_ros.ros.entry:recorder",
            "graph_container = deadzone_es_ros.ros.entry:graph_container",
        ],
    },
)
