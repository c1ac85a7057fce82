"""Environment variables between an orchestrator and the processes it starts, and a child's end
with its parent (:func:`exit_with_parent`); no rclpy import (the benchmarks' probes use it too)."""

import faulthandler
import os
import signal
import sys
import time

#: The orchestrating process whose death ends the node (:func:`exit_with_parent`).
PARENT_PID_ENV = "DEADZONE_ES_PARENT_PID"
#: A directory where a node writes ``<node>.report.json`` at exit (what its ``report()`` returns).
REPORT_DIR_ENV = "DEADZONE_ES_REPORT_DIR"
#: Written by the recorder into the report directory every flush: ``{topic: messages received}``,
#: so an orchestrator can keep the publishers alive until the recorder has caught up.
RECORDER_PROGRESS_FILE = "recorder.progress.json"
#: graph_container's option (before --ros-args) for in-process delivery between its nodes.
INTRA_PROCESS_FLAG = "--use-intra-process-comms"


def exit_with_parent(grace_s: float = 10.0, poll_s: float = 0.5, hard: bool = False) -> None:
    """If an orchestrator asked for it (``DEADZONE_ES_PARENT_PID``), end with it, however it ends.

    Linux: ``PR_SET_PDEATHSIG`` makes the kernel send SIGTERM (a clean stop) when the parent
    dies, even by SIGKILL. (The kernel sends it when the parent *thread* that forked this
    process exits, which is why the orchestrator forks from a long-lived thread, see
    :mod:`.orchestration.processes`; the node's own session does not matter to it.) A parent
    already gone before the prctl took effect is caught at once. A watchdog thread also checks
    the parent pid every ``poll_s``: it sends the SIGTERM where there is no prctl (not Linux),
    and if the process still runs ``grace_s`` after the parent went, it ends it hard.

    ``hard``: a helper with nothing to save (``bench graph``'s echo) is sent SIGKILL, not
    SIGTERM: the kernel ends it with its parent, whatever its executor or its priority (an
    EventsExecutor does not return on SIGTERM; a SCHED_FIFO spin can starve the watchdog).
    """
    wanted = os.environ.get(PARENT_PID_ENV, "")
    if not wanted.isdigit():
        return
    parent = int(wanted)
    armed = False
    if sys.platform.startswith("linux"):
        import ctypes

        PR_SET_PDEATHSIG = 1
        try:
            death = signal.SIGKILL if hard else signal.SIGTERM
            armed = ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(death), 0, 0, 0) == 0
        except (OSError, AttributeError):
            armed = False
    if os.getppid() != parent:               # the parent died before prctl took effect
        os.kill(os.getpid(), signal.SIGKILL if hard else signal.SIGTERM)
        armed = True                         # the SIGTERM is sent; the watchdog only enforces

    import threading

    def watchdog() -> None:
        while os.getppid() == parent:
            time.sleep(poll_s)
        if not armed:
            os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(grace_s)                  # a clean stop normally takes well under a second
        print(f"parent {parent} is gone and this process did not stop within {grace_s:g} s: exiting",
              file=sys.stderr, flush=True)
        faulthandler.dump_traceback(all_threads=True)
        os._exit(1)

    threading.Thread(target=watchdog, name="exit-with-parent", daemon=True).start()
