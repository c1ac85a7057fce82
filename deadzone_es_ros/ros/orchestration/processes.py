"""Child processes that never outlive the process orchestrating them (ROS-free).

:class:`ProcessSet` starts each child in its own session (so a Ctrl-C on the terminal reaches
the orchestrator only, which then stops the children in order) and guarantees that the
children stop however the orchestrator ends:

* :meth:`ProcessSet.stop` (Graph.stop): SIGINT to each child's process group, SIGKILL (after
  SIGUSR1: faulthandler stacks into the child's log) once ``grace_s`` has passed;
* SIGTERM or SIGHUP to the orchestrator: while a set has live children, a handler (installed
  only over the default disposition, on the main thread; the previous handlers come back when
  the last set stops) raises :class:`Terminated`, a ``KeyboardInterrupt``, so the stack
  unwinds through ``with Graph`` / ``finally`` into ``stop()`` exactly as for Ctrl-C (and
  pytest ends its session, tearing its fixtures down);
* an exception, garbage collection or interpreter exit: a ``weakref.finalize`` (run at exit
  too) does the same SIGINT-then-SIGKILL;
* SIGKILL (or any death that runs no code): each child has ``PR_SET_PDEATHSIG`` (see
  :func:`deadzone_es_ros.ros.environment.exit_with_parent`, enabled by ``DEADZONE_ES_PARENT_PID``).
  Linux sends that signal when the *thread* that forked the child exits, so children are
  always forked from a long-lived thread: the main thread, or else one spawner thread that
  lives as long as the process.

``pids.json`` in the log directory records the orchestrator's and every child's PID (each
child leads its own process group and session: pgid = sid = pid).
"""

from __future__ import annotations

import json
import os
import queue
import signal
import subprocess
import threading
import time
import weakref
from typing import Any, Mapping

PIDS_FILE = "pids.json"

#: Signals turned into :class:`Terminated` while children are running.
TERMINATING_SIGNALS = tuple(s for s in (getattr(signal, "SIGTERM", None), getattr(signal, "SIGHUP", None))
                            if s is not None)


class Terminated(KeyboardInterrupt):
    """The orchestrator got SIGTERM or SIGHUP: handled like Ctrl-C (a KeyboardInterrupt)."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum
        self.signame = signal.Signals(signum).name


def wait_until(condition, timeout_s: float, what: str = "condition", poll_s: float = 0.005):
    """Poll ``condition()`` until it returns something true (returned), every ``poll_s``;
    ``TimeoutError`` naming ``what`` after ``timeout_s``. For events: never to let time pass."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() > deadline:
            raise TimeoutError(f"{what}: not within {timeout_s:g} s")
        time.sleep(poll_s)


def interruption_name(exc: BaseException) -> str:
    """'SIGTERM' / 'SIGHUP' for :class:`Terminated`, 'SIGINT' for any other KeyboardInterrupt."""
    return exc.signame if isinstance(exc, Terminated) else "SIGINT"


# -- SIGTERM/SIGHUP -> Terminated while any set has live children --------------------------------
_guard_lock = threading.RLock()
_guard_users = 0
_guard_previous: dict[int, Any] = {}
_stopping = 0          # > 0 while a stop() runs: a signal then must not interrupt it
_pending: list[int] = []   # signals that came during a stop: delivered again once it is over


def _raise_terminated(signum, frame) -> None:
    if _stopping:
        _pending.append(signum)        # already stopping everything: let it finish first
        return
    raise Terminated(signum)


def _acquire_guard() -> None:
    global _guard_users
    with _guard_lock:
        _guard_users += 1
        if threading.current_thread() is not threading.main_thread():
            return                     # only the main thread may set handlers (and runs them)
        for signum in TERMINATING_SIGNALS:
            try:
                if signum not in _guard_previous and signal.getsignal(signum) is signal.SIG_DFL:
                    _guard_previous[signum] = signal.signal(signum, _raise_terminated)
            except (ValueError, OSError):    # nohup's SIG_IGN and an application's handler stay
                pass


def _release_guard() -> None:
    global _guard_users
    pending: list[int] = []
    with _guard_lock:
        _guard_users = max(0, _guard_users - 1)
        if _guard_users or threading.current_thread() is not threading.main_thread():
            return                     # (off the main thread the handler stays: harmless)
        for signum, previous in list(_guard_previous.items()):
            try:
                if signal.getsignal(signum) is _raise_terminated:
                    signal.signal(signum, previous)
            except (ValueError, OSError):
                continue
            del _guard_previous[signum]
        pending = sorted(set(_pending))
        _pending.clear()
    for signum in pending:             # a SIGTERM that came during the stop still ends the process
        signal.raise_signal(signum)


# -- forking from a long-lived thread --------------------------------------------------------------
_spawner_lock = threading.Lock()
_spawner_queue: "queue.Queue | None" = None


def _spawner_loop(jobs: "queue.Queue") -> None:
    while True:
        fn, box, done = jobs.get()
        try:
            box["value"] = fn()
        except BaseException as exc:  # noqa: BLE001 - handed back to the caller
            box["error"] = exc
        done.set()


def on_long_lived_thread(fn):
    """``fn()`` on the main thread if called there, else on one spawner thread that lives as
    long as the process (PDEATHSIG fires when the forking thread exits, not the process)."""
    global _spawner_queue
    if threading.current_thread() is threading.main_thread():
        return fn()
    with _spawner_lock:
        if _spawner_queue is None:
            _spawner_queue = queue.Queue()
            threading.Thread(target=_spawner_loop, args=(_spawner_queue,), name="deadzone-es-spawner",
                             daemon=True).start()
    box: dict = {}
    done = threading.Event()
    _spawner_queue.put((fn, box, done))
    done.wait()
    if "error" in box:
        raise box["error"]
    return box["value"]


# -- stopping ----------------------------------------------------------------------------------------
def _signal_group(proc: subprocess.Popen, signum: int) -> None:
    try:
        os.killpg(proc.pid, signum)      # the child leads its own group (start_new_session)
    except (ProcessLookupError, PermissionError):
        pass


def terminate(processes: Mapping[str, subprocess.Popen], grace_s: float = 5.0) -> list[str]:
    """SIGINT each live child's process group, wait up to ``grace_s`` in all, then SIGUSR1
    (stacks into its log) and SIGKILL the ones still running. Returns the names killed.

    A Ctrl-C (KeyboardInterrupt) while waiting cuts the grace period short (SIGKILL now) and is
    raised again once every child is gone; SIGTERM/SIGHUP meanwhile wait until the end."""
    global _stopping
    with _guard_lock:
        _stopping += 1
    interrupted: BaseException | None = None
    try:
        for proc in processes.values():
            if proc.poll() is None:
                _signal_group(proc, signal.SIGINT)
        deadline = time.monotonic() + grace_s
        killed = []
        for name, proc in processes.items():
            try:
                if interrupted is None:
                    proc.wait(timeout=max(0.0, deadline - time.monotonic()))
                elif proc.poll() is None:
                    raise subprocess.TimeoutExpired(proc.args, 0)
            except (subprocess.TimeoutExpired, KeyboardInterrupt) as exc:
                if isinstance(exc, KeyboardInterrupt):
                    interrupted = exc
                if proc.poll() is not None:
                    continue
                killed.append(name)
                if interrupted is None:
                    _signal_group(proc, signal.SIGUSR1)
                    try:
                        proc.wait(timeout=0.5)
                    except subprocess.TimeoutExpired:
                        pass
                _signal_group(proc, signal.SIGKILL)
                _wait_uninterrupted(proc)
        if interrupted is not None:
            raise interrupted
        return killed
    finally:
        with _guard_lock:
            _stopping -= 1


def _wait_uninterrupted(proc: subprocess.Popen) -> None:
    """Reap a SIGKILLed child, whatever Ctrl-C arrives meanwhile (it dies at once anyway)."""
    while True:
        try:
            proc.wait()
            return
        except KeyboardInterrupt:
            continue


def _release(log_files: dict, state: dict) -> None:
    state["stopped"] = True
    for log in log_files.values():
        try:
            log.close()
        except OSError:
            pass
    if state.get("guarded"):
        state["guarded"] = False
        _release_guard()


def _finalize(processes: dict, log_files: dict, state: dict, grace_s: float) -> None:
    """The safety net (garbage collection, interpreter exit): stop what is still running."""
    if state.get("stopped"):
        return
    try:
        terminate(processes, grace_s)
    finally:
        _release(log_files, state)


class ProcessSet:
    """Named child processes, each in its own session, logging to ``<log_dir>/<name>.log``."""

    def __init__(self, log_dir: str, grace_s: float = 5.0):
        self.log_dir = log_dir
        self.processes: dict[str, subprocess.Popen] = {}
        self._log_files: dict[str, Any] = {}
        self._state = {"stopped": False, "guarded": False}
        self._finalizer = weakref.finalize(self, _finalize, self.processes, self._log_files, self._state, grace_s)

    @property
    def stopped(self) -> bool:
        return self._state["stopped"]

    def spawn(self, name: str, cmd: list[str], env: Mapping[str, str]) -> subprocess.Popen:
        if self._state["stopped"]:
            raise RuntimeError("this process set was stopped")
        if not self._state["guarded"]:
            self._state["guarded"] = True
            _acquire_guard()
        old = self._log_files.get(name)
        if old is not None:                    # a restart: the log goes on
            old.close()
        log = open(os.path.join(self.log_dir, f"{name}.log"), "a" if old is not None else "w", encoding="utf-8")
        self._log_files[name] = log
        proc = on_long_lived_thread(lambda: subprocess.Popen(
            cmd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=dict(env),
            start_new_session=True))
        self.processes[name] = proc
        self.write_pids()
        return proc

    def pids(self) -> dict:
        return {"orchestrator": os.getpid(), "nodes": {n: p.pid for n, p in self.processes.items()}}

    def write_pids(self) -> None:
        path = os.path.join(self.log_dir, PIDS_FILE)
        try:
            with open(path + ".tmp", "w", encoding="utf-8") as fh:
                json.dump(self.pids(), fh, sort_keys=True)
            os.replace(path + ".tmp", path)
        except OSError:
            pass

    def stop(self, grace_s: float = 5.0, last: tuple[str, ...] = (), last_grace_s: float = 60.0) -> list[str]:
        """Stop every child (SIGINT, then SIGKILL after ``grace_s``); the names killed.

        The children named in ``last`` (the recorder) are stopped only once the others are gone,
        with ``last_grace_s``: a recorder behind a busy host still takes what is queued for it."""
        if self._state["stopped"]:
            return []
        try:
            first = {n: p for n, p in self.processes.items() if n not in last}
            later = {n: p for n, p in self.processes.items() if n in last}
            return terminate(first, grace_s) + (terminate(later, last_grace_s) if later else [])
        finally:
            if all(proc.poll() is not None for proc in self.processes.values()):
                self._finalizer.detach()
                _release(self._log_files, self._state)
            # else (interrupted before any SIGKILL): the finalizer still stops them at exit
