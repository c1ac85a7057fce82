"""Shared test setup. FIRST: localhost-only discovery and a ROS domain for this test run,
before anything imports rclpy (every graph test and every node process inherits them).

Tests that start node processes carry the ``graph`` marker (``pytest -m "not graph"`` runs the
rest). Graphs are started with the ``graph`` fixture (one graph per test) or, when several
tests read one run, with ``module_graph`` (one factory per module; its graphs are stopped when
the module's last test is done). Only one graph of a module is alive at a time: they all use
the run's ROS_DOMAIN_ID.
"""

import os

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 101))


def _worker_domain(base: str, worker: str) -> str:
    """pytest-xdist worker ``gw0`` runs on the run's domain, ``gwN`` (1 ≤ N ≤ 11) on base + 10 + N
    (wrapped into 1..101). The graph tests' own processes use base + 22 … 72 (``ros_domain``) on
    whichever worker runs the graph group, so no two workers ever share a domain."""
    index = int(worker[2:]) if worker.startswith("gw") and worker[2:].isdigit() else 0
    return str(1 + (int(base) - 1 + (10 + index if index else 0)) % 101)


if os.environ.get("PYTEST_XDIST_WORKER"):
    os.environ["ROS_DOMAIN_ID"] = _worker_domain(os.environ["ROS_DOMAIN_ID"], os.environ["PYTEST_XDIST_WORKER"])

import pytest  # noqa: E402

from tests.paths import CLMOESP, PHYSICAL, ROOT  # noqa: E402,F401


@pytest.fixture
def physical_config():
    """Path of config/physical.yaml (the complete thesis experiment)."""
    return PHYSICAL


class _GraphFactory:
    """``factory(overrides, mode=..., nodes=..., ...)`` -> a started Graph (logs under ``base``)."""

    def __init__(self, base):
        self.base = base
        self.graphs = []

    def __call__(self, overrides=None, param_files=(PHYSICAL,), **kwargs):
        from deadzone_es_ros.ros.orchestration.graph import Graph

        kwargs.setdefault("log_dir", str(self.base / f"graph{len(self.graphs)}"))
        kwargs.setdefault("match_timeout", 60.0)       # a loaded host starts Python slowly
        g = Graph(list(param_files), overrides or {}, **kwargs)
        self.graphs.append(g)
        g.start()
        return g

    def stop_all(self):
        for g in self.graphs:
            g.stop()


@pytest.fixture
def graph(tmp_path):
    """Factory: ``graph(overrides, mode=..., nodes=..., ...)`` returns a started
    :class:`deadzone_es_ros.ros.orchestration.graph.Graph` on config/physical.yaml (logs in
    tmp_path); every graph is stopped at teardown, whatever the test did."""
    factory = _GraphFactory(tmp_path)
    yield factory
    factory.stop_all()


@pytest.fixture(scope="module")
def module_graph(tmp_path_factory, request):
    """Like ``graph``, for module-scoped fixtures that share one run between several tests."""
    factory = _GraphFactory(tmp_path_factory.mktemp(request.module.__name__.rsplit(".", 1)[-1]))
    yield factory
    factory.stop_all()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """A failing graph test carries the tail of every node's log in its report (CI shows only
    the report: the logs in tmp_path are gone with the runner)."""
    outcome = yield
    report = outcome.get_result()
    if report.when != "call" or not report.failed:
        return
    for fixture in ("graph", "module_graph"):
        factory = item.funcargs.get(fixture) if hasattr(item, "funcargs") else None
        for index, g in enumerate(getattr(factory, "graphs", ())):
            try:
                text = g.log_tails()
            except Exception as exc:  # noqa: BLE001 - diagnostics never hide the failure itself
                text = f"(logs not readable: {exc})"
            report.sections.append((f"{fixture} {index}: node logs", text))


def pytest_itemcollected(item):
    """Safety net: a test that uses a graph fixture is a graph test even if its marker was
    forgotten. scripts/test runs the graph tests in a pytest run of their own, one at a time
    (pytest-xdist's --dist loadgroup did not keep them on one worker here: two graphs ran at once)."""
    if {"graph", "module_graph"} & set(getattr(item, "fixturenames", ())):
        if item.get_closest_marker("graph") is None:
            item.add_marker(pytest.mark.graph)
    # the README's and docs/' command blocks (pytest-codeblocks) run with the graph tests, one at a
    # time in file order (scripts/test): a block may use what an earlier block of its page wrote
    if item.path.suffix == ".md":
        if item.get_closest_marker("graph") is None:
            item.add_marker(pytest.mark.graph)
        item.repr_failure = _command_block_failure


def _command_block_failure(excinfo, style=None):
    """A failed command block's report as text: the block, its exit status and its output.
    (pytest-codeblocks reports ``excinfo.value.args[0]``, for a failed command its exit status,
    an int, which pytest-xdist cannot carry back from a worker: the whole run crashed.)"""
    import subprocess

    exc = excinfo.value
    if isinstance(exc, subprocess.CalledProcessError):
        def text(data):
            return data.decode(errors="replace") if isinstance(data, bytes) else str(data or "")

        return (f"command block exited {exc.returncode}:\n{exc.cmd}\n--- stdout ---\n{text(exc.stdout)[-3000:]}"
                f"\n--- stderr ---\n{text(exc.stderr)[-3000:]}")
    return str(exc.args[0]) if exc.args else repr(exc)
