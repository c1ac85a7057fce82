"""deadzone_es_ros is a correct ament_python package and a correct pip package.

A real `colcon build` (colcon-core + colcon-ros from requirements.txt, the tools a ROS 2 Jazzy
machine uses) builds a workspace holding a copy of the sources, plain and with --symlink-install.
The colcon_prefix tests repeat the setup.py call colcon's ament_python build makes (colcon-core's
PythonBuildTask without --symlink-install) so that a failure shows which step broke:

    python setup.py egg_info --egg-base BUILD build --build-base BUILD/build \
        install --prefix PREFIX --record BUILD/install.log --single-version-externally-managed

with PREFIX/lib/pythonX.Y/site-packages on PYTHONPATH, and check the layout `ros2 run` and
`ros2 pkg` rely on. The pip tests install the same copy with pip, with no index and no build
isolation (the pinned setuptools and wheel of .venv build it), and check that the console scripts
land in bin/ despite setup.cfg, with a launcher for each in lib/deadzone_es_ros/ (setup.py's
bdist_wheel/editable_wheel hook) so that `ros2 run` finds them too. No network is used.
"""

import os
import re
import shutil
import subprocess
import sys
import sysconfig
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import pytest

import deadzone_es_ros

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = "deadzone_es_ros"
#: every console script of setup.py (the nodes, the CLI, and whatever else it declares)
EXECUTABLES = tuple(re.findall(r'"([\w-]+) = deadzone_es_ros[\w.]*:\w+"', (ROOT / "setup.py").read_text()))
NODES = ("plant", "controller", "extremum_seeker")
# The files every install puts in share/deadzone_es_ros/config/: parameter files and the Foxglove layout.
PARAMETER_FILES = ("physical.yaml", "clmoesp.yaml", "foxglove_layout.json")
SOURCES = ("setup.py", "setup.cfg", "package.xml", "resource", "config", PACKAGE)
PYTHON_LIB = Path(sysconfig.get_path("purelib", vars={"base": "", "platbase": ""}).lstrip(os.sep))


def _run(command, cwd, env=None):
    completed = subprocess.run(command, cwd=cwd, env=env, stdin=subprocess.DEVNULL,
                               capture_output=True, text=True, timeout=120)
    assert completed.returncode == 0, (
        f"{' '.join(map(str, command))} failed ({completed.returncode}):\n"
        f"{completed.stdout[-3000:]}\n{completed.stderr[-3000:]}")
    return completed


def _clean_env(**extra):
    env = {key: value for key, value in os.environ.items() if key != "PYTHONPATH"}
    env.update(PIP_NO_INPUT="1", PIP_DISABLE_PIP_VERSION_CHECK="1", PYTHONDONTWRITEBYTECODE="1")
    env.update(extra)
    return env


def _copy_sources(destination):
    """Copy the files a colcon workspace or an sdist holds, so builds leave the repo untouched."""
    destination.mkdir(parents=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info", "*.pyc")
    for name in SOURCES:
        source = ROOT / name
        if source.is_dir():
            shutil.copytree(source, destination / name, ignore=ignore)
        else:
            shutil.copy2(source, destination / name)
    return destination


@pytest.fixture(scope="module")
def source_copy(tmp_path_factory):
    return _copy_sources(tmp_path_factory.mktemp("src") / PACKAGE)


@pytest.fixture(scope="module")
def colcon_prefix(source_copy, tmp_path_factory):
    """Install prefix of a colcon-style (ament_python, non-symlink) build of the package."""
    work = tmp_path_factory.mktemp("colcon")
    build_base, prefix = work / "build" / PACKAGE, work / "install" / PACKAGE
    build_base.mkdir(parents=True)
    (prefix / PYTHON_LIB).mkdir(parents=True)
    _run([sys.executable, "setup.py",
          "egg_info", "--egg-base", os.path.relpath(build_base, source_copy),
          "build", "--build-base", str(build_base / "build"),
          "install", "--prefix", str(prefix), "--record", str(build_base / "install.log"),
          "--single-version-externally-managed"],
         cwd=source_copy, env=_clean_env(PYTHONPATH=str(prefix / PYTHON_LIB)))
    return prefix


def _pip_install(source_copy, prefix, *options):
    # --ignore-installed: without it pip uninstalls the environment's own (editable) install of
    # deadzone_es_ros before installing into the prefix, breaking the environment running the tests.
    _run([sys.executable, "-m", "pip", "install", "--no-index", "--no-deps", "--ignore-installed",
          "--no-build-isolation", "--no-warn-script-location", "--prefix", str(prefix), *options],
         cwd=source_copy, env=_clean_env())
    return prefix


@pytest.fixture(scope="module")
def pip_prefix(source_copy, tmp_path_factory):
    """Prefix of a regular (wheel-based) `pip install .`."""
    return _pip_install(source_copy, tmp_path_factory.mktemp("pip") / "prefix", ".")


def _package_xml():
    return ElementTree.parse(ROOT / "package.xml").getroot()


def test_package_xml_is_format_3_with_ament_python_build_type():
    package = _package_xml()
    assert package.tag == "package"
    assert package.get("format") == "3"
    assert package.findtext("name") == PACKAGE
    assert package.findtext("license") == "Apache-2.0"
    assert package.find("maintainer").get("email")
    assert package.findtext("export/build_type") == "ament_python"
    exec_depends = {element.text for element in package.findall("exec_depend")}
    assert {"rclpy", "std_msgs", "sensor_msgs", "rosgraph_msgs"} <= exec_depends


def test_package_xml_setup_py_and_module_agree_on_version(source_copy):
    setup_py_version = _run([sys.executable, "setup.py", "--version"], cwd=source_copy,
                            env=_clean_env()).stdout.strip().splitlines()[-1]
    package_xml_version = _package_xml().findtext("version")
    assert re.fullmatch(r"\d+\.\d+\.\d+", package_xml_version), package_xml_version
    assert setup_py_version == package_xml_version == deadzone_es_ros.__version__


def test_ament_index_marker_matches_package_name(source_copy):
    marker = ROOT / "resource" / PACKAGE
    assert marker.is_file()
    name = _run([sys.executable, "setup.py", "--name"], cwd=source_copy, env=_clean_env())
    assert name.stdout.strip().splitlines()[-1] == PACKAGE


def test_colcon_install_registers_package_in_ament_index(colcon_prefix):
    assert (colcon_prefix / "share/ament_index/resource_index/packages" / PACKAGE).is_file()


def test_colcon_install_puts_package_xml_and_parameter_files_in_share(colcon_prefix):
    share = colcon_prefix / "share" / PACKAGE
    assert (share / "package.xml").read_bytes() == (ROOT / "package.xml").read_bytes()
    for name in PARAMETER_FILES:
        assert (share / "config" / name).read_bytes() == (ROOT / "config" / name).read_bytes()


@pytest.mark.parametrize("executable", EXECUTABLES)
def test_colcon_install_puts_executable_where_ros2_run_finds_it(colcon_prefix, executable):
    path = colcon_prefix / "lib" / PACKAGE / executable
    assert path.is_file(), f"{path} missing; lib/{PACKAGE} holds " \
        f"{sorted(p.name for p in path.parent.glob('*')) if path.parent.is_dir() else 'nothing'}"
    assert os.access(path, os.X_OK)
    assert not (colcon_prefix / "bin" / executable).exists()


def test_colcon_install_makes_package_importable_from_install_prefix(colcon_prefix):
    """With install/setup.bash sourced, PYTHONPATH leads to the installed copy, not the sources."""
    site_packages = colcon_prefix / PYTHON_LIB
    env = _clean_env(PYTHONPATH=str(site_packages))
    where = "import deadzone_es_ros; print(deadzone_es_ros.__file__)"
    imported = _run([sys.executable, "-c", where], cwd=colcon_prefix, env=env).stdout.strip()
    assert Path(imported).is_relative_to(site_packages)


@pytest.mark.parametrize("executable", EXECUTABLES)
def test_pip_install_puts_console_script_in_bin_and_a_launcher_where_ros2_run_looks(pip_prefix, executable):
    script = pip_prefix / "bin" / executable
    assert script.is_file() and os.access(script, os.X_OK)
    assert script.read_text().startswith(f"#!{sys.executable}")
    launcher = pip_prefix / "lib" / PACKAGE / executable
    assert launcher.is_file() and os.access(launcher, os.X_OK)
    assert launcher.read_text().startswith("#!/bin/sh") and f"../../bin/{executable}" in launcher.read_text()


def _pip_env(prefix):
    """The environment of a shell where the pip-installed prefix is the Python path and the
    ament prefix (what `source <ws>/install/setup.sh` or a venv's activation give)."""
    return _clean_env(PYTHONPATH=str(prefix / PYTHON_LIB), AMENT_PREFIX_PATH=str(prefix),
                      ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")


def _ros2_pkg_executables(prefix):
    """What `ros2 pkg executables deadzone_es_ros` lists (ros2pkg's get_executable_paths):
    the executable files of <prefix>/lib/deadzone_es_ros/ of the prefix the ament index names."""
    code = ("import os; from ament_index_python.packages import get_package_prefix; "
            f"lib = os.path.join(get_package_prefix({PACKAGE!r}), 'lib', {PACKAGE!r}); "
            "print(get_package_prefix(" + repr(PACKAGE) + ")); "
            "[print(n) for n in sorted(os.listdir(lib)) if os.access(os.path.join(lib, n), os.X_OK)]")
    lines = _run([sys.executable, "-c", code], cwd=prefix, env=_pip_env(prefix)).stdout.split()
    return lines[0], lines[1:]


def test_pip_install_lets_ros2_pkg_find_every_executable(pip_prefix):
    found_prefix, executables = _ros2_pkg_executables(pip_prefix)
    assert Path(found_prefix) == pip_prefix
    assert executables == sorted(EXECUTABLES)


@pytest.mark.parametrize("node", NODES)
def test_pip_installed_launcher_runs_the_node_entry_point_help(pip_prefix, node):
    """`ros2 run deadzone_es_ros NODE --help` after `pip install .`: the launcher in lib/ runs the
    console script in bin/, which imports the prefix's copy and prints the node's parameters
    (the entry points answer --help without rclpy)."""
    launcher = pip_prefix / "lib" / PACKAGE / node
    done = _run([str(launcher), "--help"], cwd=pip_prefix, env=_pip_env(pip_prefix))
    assert done.stdout.startswith(f"usage: ros2 run {PACKAGE} {node}")
    assert "sample_time = 0.01:" in done.stdout and "mode = \"lockstep\":" in done.stdout
    where = _run([sys.executable, "-c", "import deadzone_es_ros; print(deadzone_es_ros.__file__)"],
                 cwd=pip_prefix, env=_pip_env(pip_prefix)).stdout.strip()
    assert Path(where).is_relative_to(pip_prefix / PYTHON_LIB)


def test_pip_installed_launchers_of_the_recorder_and_the_cli_answer_help(pip_prefix):
    env = _pip_env(pip_prefix)
    recorder = _run([str(pip_prefix / "lib" / PACKAGE / "recorder"), "--help"], cwd=pip_prefix, env=env).stdout
    assert "bag_path" in recorder
    cli = _run([str(pip_prefix / "lib" / PACKAGE / "deadzone-es"), "--help"], cwd=pip_prefix, env=env).stdout
    assert cli.startswith("usage: deadzone-es")


def test_pip_installed_launcher_without_its_console_script_says_so_in_one_line(pip_prefix, tmp_path):
    moved = tmp_path / "lib" / PACKAGE
    moved.mkdir(parents=True)
    shutil.copy2(pip_prefix / "lib" / PACKAGE / "plant", moved / "plant")
    done = subprocess.run([str(moved / "plant"), "--help"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 127 and done.stdout == ""
    assert len(done.stderr.splitlines()) == 1 and "console script" in done.stderr


def test_pip_install_keeps_ament_resources_under_share(pip_prefix):
    assert (pip_prefix / "share/ament_index/resource_index/packages" / PACKAGE).is_file()
    for name in PARAMETER_FILES:
        assert (pip_prefix / "share" / PACKAGE / "config" / name).is_file()


def test_setup_env_editable_install_puts_console_scripts_in_bin(source_copy, tmp_path):
    """The editable install scripts/setup_env does (PEP 660) ignores setup.cfg's script dirs."""
    prefix = _pip_install(source_copy, tmp_path / "prefix", "--use-pep517", "-e", ".")
    assert sorted(path.name for path in (prefix / "bin").iterdir()) == sorted(EXECUTABLES)
    assert not (prefix / "lib" / PACKAGE).exists()     # (setuptools 68's editable wheel has no data files)


@pytest.mark.parametrize("executable", EXECUTABLES)
def test_environment_running_the_tests_has_console_script_in_bin(executable):
    """scripts/setup_env's editable install left the console scripts beside .venv's python."""
    environment = Path(sys.prefix)
    script = environment / "bin" / executable
    assert script.is_file() and os.access(script, os.X_OK), \
        f"{script} missing: run scripts/setup_env (lib/{PACKAGE} exists: " \
        f"{(environment / 'lib' / PACKAGE).exists()})"


def _colcon_build(workspace, *options):
    """`colcon build` of a workspace holding a copy of the sources; returns the install prefix."""
    _copy_sources(workspace / "src" / PACKAGE)
    _run([sys.executable, "-m", "colcon", "--log-base", str(workspace / "log"), "build",
          "--base-paths", str(workspace / "src"), "--build-base", str(workspace / "build"),
          "--install-base", str(workspace / "install"), "--event-handlers", "console_direct-",
          *options], cwd=workspace, env=_clean_env())
    return workspace / "install" / PACKAGE


def _ros2_run(workspace, executable, *arguments):
    """What `source install/setup.sh && ros2 run deadzone_es_ros EXECUTABLE ARGS` runs."""
    find_executable = (
        "import os, sys; from ament_index_python.packages import get_package_prefix; "
        f"print(os.path.join(get_package_prefix({PACKAGE!r}), 'lib', {PACKAGE!r}, sys.argv[1]))")
    script = (f'. "{workspace}/install/setup.sh" && '
              f'exec "$(python3 -c "{find_executable}" {executable})" "$@"')
    env = _clean_env(PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
                     ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env.pop("AMENT_PREFIX_PATH", None)
    return _run(["bash", "-c", script, "ros2-run", *arguments], cwd=workspace, env=env)


def _check_colcon_layout(prefix):
    assert (prefix / "share/ament_index/resource_index/packages" / PACKAGE).is_file()
    for name in PARAMETER_FILES:
        assert (prefix / "share" / PACKAGE / "config" / name).is_file()
    installed = sorted(path.name for path in (prefix / "lib" / PACKAGE).iterdir())
    assert installed == sorted(EXECUTABLES)
    assert all(os.access(prefix / "lib" / PACKAGE / name, os.X_OK) for name in installed)
    for name in installed:             # colcon's own console scripts, not the pip launchers
        text = (prefix / "lib" / PACKAGE / name).read_text()
        assert text.startswith("#!") and "python" in text.splitlines()[0] and "../../bin/" not in text, name
    assert not (prefix / "bin").exists()


def test_colcon_build_lets_ros2_run_find_and_start_the_cli(tmp_path):
    prefix = _colcon_build(tmp_path)
    _check_colcon_layout(prefix)
    usage = _ros2_run(tmp_path, "deadzone-es", "--help").stdout
    assert usage.startswith("usage: deadzone-es")
    assert _ros2_run(tmp_path, "plant", "--help").stdout.startswith(f"usage: ros2 run {PACKAGE} plant")


def test_colcon_symlink_install_links_parameter_files_and_keeps_executables_in_lib(tmp_path):
    prefix = _colcon_build(tmp_path, "--symlink-install")
    _check_colcon_layout(prefix)
    assert _ros2_run(tmp_path, "controller", "--help").stdout.startswith(f"usage: ros2 run {PACKAGE} controller")
    for name in PARAMETER_FILES:
        installed = prefix / "share" / PACKAGE / "config" / name
        assert installed.is_symlink()
        assert installed.resolve() == (tmp_path / "src" / PACKAGE / "config" / name).resolve()
