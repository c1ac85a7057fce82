"""No orphaned node: however the orchestrating process ends, the nodes it started end too.

Each test starts an orchestrator in its own session (``deadzone-es run``, a script holding a
:class:`Graph`, or pytest itself), waits until its graph really runs, ends the orchestrator
(SIGTERM, SIGHUP, SIGKILL, an exception), and checks that every node PID it recorded in
``<log dir>/pids.json`` is gone (a zombie counts as gone) within a generous deadline.
"""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from tests.paths import DEADLINE_S, PHYSICAL, ROOT, ros_domain, wait_for

pytestmark = pytest.mark.graph

NODE_NAMES = {"plant", "controller", "extremum_seeker"}
#: A node stops in about a second; allow a slow, loaded host plenty more.
NODES_GONE_S = 30.0
LONG_T_END = "5000.0"          # simulated seconds: still running whenever the test ends it


def alive(pid: int) -> bool:
    """True while ``pid`` exists and is not a zombie."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as fh:
            state = fh.read().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state not in ("Z", "X")


def read_pids(log_dir) -> dict | None:
    try:
        with open(os.path.join(log_dir, "pids.json"), encoding="utf-8") as fh:
            return json.load(fh)
    except (OSError, ValueError):
        return None


def node_pids(log_dir) -> dict:
    pids = read_pids(log_dir)
    return dict(pids["nodes"]) if pids else {}


def assert_nodes_gone(pids: dict, timeout: float = NODES_GONE_S) -> None:
    deadline = time.monotonic() + timeout
    while True:
        left = {name: pid for name, pid in pids.items() if alive(pid)}
        if not left:
            return
        if time.monotonic() > deadline:
            pytest.fail(f"node processes still alive {timeout:g} s after their orchestrator ended: {left}")
        time.sleep(0.1)


@pytest.fixture
def reaper():
    """Whatever a test leaves behind (it failed): SIGKILL it, by the PIDs it recorded."""
    procs, log_dirs = [], []
    yield procs, log_dirs
    for proc in procs:
        if proc.poll() is None:
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            proc.wait()
    for log_dir in log_dirs:
        for pid in node_pids(log_dir).values():
            if alive(pid):
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass


def child_env(offset: int) -> dict:
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(ros_domain(offset))
    env["PYTHONUNBUFFERED"] = "1"
    env["PYTHONPATH"] = ROOT + os.pathsep + env.get("PYTHONPATH", "")
    return env


def wait_until_running(proc, log_dir, stderr_path, marker: str) -> dict:
    """Until the orchestrator says its graph runs (``marker`` on its stderr) and pids.json names
    the three nodes; fails early if the orchestrator exits first. Returns {node: pid}."""
    def running():
        if proc.poll() is not None:
            with open(stderr_path, encoding="utf-8", errors="replace") as fh:
                pytest.fail(f"orchestrator exited {proc.returncode} before its graph ran:\n{fh.read()[-3000:]}")
        with open(stderr_path, encoding="utf-8", errors="replace") as fh:
            said = marker in fh.read()
        pids = node_pids(log_dir)
        return pids if said and NODE_NAMES <= set(pids) else None

    pids = wait_for(running, timeout=3 * DEADLINE_S, what="the orchestrator's graph running", poll=0.1)
    assert read_pids(log_dir)["orchestrator"] == proc.pid
    for name, pid in pids.items():
        assert alive(pid), f"{name} is not running"
    return pids


def start_run_verb(tmp_path, offset: int, reaper, *extra):
    log_dir = tmp_path / "logs"
    stdout, stderr = tmp_path / "stdout.txt", tmp_path / "stderr.txt"
    cmd = [sys.executable, "-m", "deadzone_es_ros.cli", "run", "--config", PHYSICAL, "--mode", "lockstep",
           "--t-end", LONG_T_END, "--log-dir", str(log_dir), *extra]
    with open(stdout, "w") as out, open(stderr, "w") as err:
        proc = subprocess.Popen(cmd, stdout=out, stderr=err, stdin=subprocess.DEVNULL, cwd=ROOT,
                                env=child_env(offset), start_new_session=True)
    reaper[0].append(proc)
    reaper[1].append(str(log_dir))
    pids = wait_until_running(proc, str(log_dir), stderr, "graph matched, running")
    return proc, pids, stdout, stderr


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM", "SIGHUP"])
def test_run_verb_ended_by_signal_stops_its_nodes_and_prints_an_interrupted_summary(tmp_path, reaper, signum):
    proc, pids, stdout, stderr = start_run_verb(tmp_path, 61 + (signum == signal.SIGHUP), reaper)
    os.kill(proc.pid, signum)
    try:
        status = proc.wait(timeout=3 * DEADLINE_S)
    except subprocess.TimeoutExpired:
        pytest.fail(f"deadzone-es run still running {3 * DEADLINE_S:g} s after {signum.name}")
    assert_nodes_gone(pids)
    err = stderr.read_text()
    assert status != 0, err[-2000:]
    assert "Traceback" not in err, err[-3000:]
    summary = json.loads(stdout.read_text())
    assert summary["stopped_reason"] == f"interrupted ({signum.name})"
    assert summary["steps"] > 0
    assert all(code is not None for code in summary["exit_codes"].values())


def test_run_verb_killed_by_sigkill_leaves_no_node_behind(tmp_path, reaper):
    proc, pids, _, _ = start_run_verb(tmp_path, 63, reaper)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=DEADLINE_S)
    assert_nodes_gone(pids)          # PR_SET_PDEATHSIG: each node gets SIGTERM from the kernel


def test_run_verb_killed_by_sigkill_leaves_no_recorder_behind(tmp_path, reaper):
    """The standalone recorder ends with its orchestrator too (it was found alive at PPID 1 an
    hour after a killed test run: it never asked for the parent-death signal)."""
    proc, pids, _, _ = start_run_verb(tmp_path, 64, reaper, "--record", str(tmp_path / "bag"))
    recorder = wait_for(lambda: node_pids(str(tmp_path / "logs")).get("recorder"), timeout=3 * DEADLINE_S,
                        what="the recorder's pid")
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=DEADLINE_S)
    assert_nodes_gone({**pids, "recorder": recorder})


GRAPH_SCRIPT = textwrap.dedent("""
    import sys, threading
    from deadzone_es_ros.ros.orchestration.graph import Graph

    config, log_dir, how = sys.argv[1:4]
    holder = {}

    def start():
        holder["graph"] = Graph([config], {"simulation.t_end": %s}, mode="lockstep", log_dir=log_dir)
        holder["graph"].start()

    if how == "worker-thread":          # the thread that forked the nodes ends before the test does
        thread = threading.Thread(target=start)
        thread.start()
        thread.join()
    else:
        start()
    graph = holder["graph"]
    reason = graph.run(sim_duration=3.0, timeout=300)
    print(f"warm-up: {reason}", file=sys.stderr, flush=True)
    if reason != "done":
        sys.exit(5)
    print("graph matched, running", file=sys.stderr, flush=True)
    if how == "exception":              # once the test has seen the nodes running
        import os, time
        deadline = time.monotonic() + 120
        while not os.path.exists(os.path.join(log_dir, "raise-now")) and time.monotonic() < deadline:
            time.sleep(0.02)
        raise RuntimeError("a bug in the orchestrating script")
    graph.run()
""" % LONG_T_END)


def start_graph_script(tmp_path, offset: int, how: str, reaper):
    log_dir = tmp_path / "logs"
    stderr = tmp_path / "stderr.txt"
    script = tmp_path / "orchestrate.py"
    script.write_text(GRAPH_SCRIPT)
    with open(stderr, "w") as err:
        proc = subprocess.Popen([sys.executable, str(script), PHYSICAL, str(log_dir), how], stdout=subprocess.DEVNULL,
                                stderr=err, stdin=subprocess.DEVNULL, cwd=ROOT, env=child_env(offset),
                                start_new_session=True)
    reaper[0].append(proc)
    reaper[1].append(str(log_dir))
    return proc, wait_until_running(proc, str(log_dir), stderr, "graph matched, running"), stderr


@pytest.mark.parametrize("how", ["main-thread", "worker-thread"])
def test_a_graph_holding_process_killed_by_sigkill_leaves_no_node_behind(tmp_path, reaper, how):
    # worker-thread: PDEATHSIG fires when the forking *thread* ends; the nodes must survive that
    # thread (the warm-up run above got "done", not "plant exited") and still end with the process.
    proc, pids, _ = start_graph_script(tmp_path, 64 + (how == "worker-thread"), how, reaper)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=DEADLINE_S)
    assert_nodes_gone(pids)


def test_an_exception_in_a_graph_holding_process_stops_its_nodes_before_it_exits(tmp_path, reaper):
    proc, pids, stderr = start_graph_script(tmp_path, 66, "exception", reaper)
    (tmp_path / "logs" / "raise-now").touch()      # the nodes were seen running: now the bug strikes
    status = proc.wait(timeout=3 * DEADLINE_S)
    assert status == 1 and "a bug in the orchestrating script" in stderr.read_text()
    # the finalizer at interpreter exit stopped them (SIGINT, SIGKILL after the grace period)
    # before the process was gone: no need to wait for PDEATHSIG
    assert_nodes_gone(pids, timeout=0.0)


PYTEST_FILE = textwrap.dedent("""
    import os, sys
    from deadzone_es_ros.ros.orchestration.graph import Graph

    def test_long_graph(tmp_path):
        log_dir = os.environ["ORPHAN_TEST_LOG_DIR"]
        with Graph([os.environ["ORPHAN_TEST_CONFIG"]], {"simulation.t_end": %s}, log_dir=log_dir) as graph:
            print("graph matched, running", file=sys.stderr, flush=True)
            graph.run()
""" % LONG_T_END)


def test_a_test_run_ended_by_sigterm_stops_its_graph(tmp_path, reaper):
    """``timeout 300 python -m pytest``: the SIGTERM ends the session, the graph's nodes end too."""
    log_dir = tmp_path / "logs"
    stderr = tmp_path / "stderr.txt"
    test_file = tmp_path / "test_long_graph.py"
    test_file.write_text(PYTEST_FILE)
    env = child_env(67)
    env.update(ORPHAN_TEST_LOG_DIR=str(log_dir), ORPHAN_TEST_CONFIG=PHYSICAL)
    cmd = [sys.executable, "-m", "pytest", "-q", "-s", "-p", "no:cacheprovider", "--rootdir", str(tmp_path),
           str(test_file)]
    with open(stderr, "w") as err:
        proc = subprocess.Popen(cmd, stdout=err, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                cwd=str(tmp_path), env=env, start_new_session=True)
    reaper[0].append(proc)
    reaper[1].append(str(log_dir))
    pids = wait_until_running(proc, str(log_dir), stderr, "graph matched, running")
    os.kill(proc.pid, signal.SIGTERM)
    status = proc.wait(timeout=3 * DEADLINE_S)
    assert_nodes_gone(pids)
    assert status != 0
    # pytest ended its session on Graph's SIGTERM handler (a KeyboardInterrupt) and tore the
    # graph down in order, rather than dying at once and leaving it to PDEATHSIG
    assert "Terminated: SIGTERM" in stderr.read_text()


def children_of(pid: int, marker: str) -> list[int]:
    """The live child processes of ``pid`` whose command line contains ``marker``."""
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat", encoding="ascii", errors="replace") as fh:
                ppid = int(fh.read().rsplit(")", 1)[1].split()[1])
            with open(f"/proc/{entry}/cmdline", "rb") as fh:
                cmdline = fh.read().replace(b"\0", b" ").decode(errors="replace")
        except (OSError, IndexError, ValueError):
            continue
        if ppid == pid and marker in cmdline and alive(int(entry)):
            found.append(int(entry))
    return found


def test_bench_graph_ended_by_sigterm_during_its_ping_pong_takes_its_echo_along(tmp_path, reaper):
    """Issue 21.5: SIGTERM to ``deadzone-es bench graph`` during its ping-pong left the echo
    child alive at PPID 1. The verb ends like Ctrl-C: its echo is gone before it exits."""
    stderr = tmp_path / "stderr.txt"
    cmd = [sys.executable, "-m", "deadzone_es_ros.cli", "bench", "graph", "--lockstep-t-end", "1",
           "--pings", "100000000", "--realtime-seconds", "1", "--no-record"]
    with open(stderr, "w") as err:
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err, stdin=subprocess.DEVNULL, cwd=ROOT,
                                env=child_env(68), start_new_session=True)
    reaper[0].append(proc)

    def echo_answering():
        if proc.poll() is not None:
            pytest.fail(f"bench graph exited {proc.returncode} before its ping-pong:\n{stderr.read_text()[-3000:]}")
        echoes = children_of(proc.pid, "--echo")
        return echoes if echoes and "ping-pong, echo on" in stderr.read_text() else None

    echoes = wait_for(echo_answering, timeout=6 * DEADLINE_S, what="bench graph's ping-pong", poll=0.1)
    try:
        os.kill(proc.pid, signal.SIGTERM)
        status = proc.wait(timeout=3 * DEADLINE_S)
        assert status == 128 + signal.SIGTERM, stderr.read_text()[-3000:]
        said = stderr.read_text()
        assert "Traceback" not in said and "bench: terminated (SIGTERM)" in said, said[-3000:]
        assert_nodes_gone({"echo": pid for pid in echoes}, timeout=0.0)   # before bench graph was gone
    finally:
        for pid in echoes:
            if alive(pid):
                os.kill(pid, signal.SIGKILL)

