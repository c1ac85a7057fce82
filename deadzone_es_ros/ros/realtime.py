"""Real-time support of the node processes (no rclpy here, unit-tested with fakes).

:class:`PeriodicSchedule` — a periodic schedule on CLOCK_MONOTONIC with absolute deadlines
t_k = t_0 + k·Ts: it sleeps (``clock_nanosleep(TIMER_ABSTIME)``) until ``wake_margin`` before
the deadline, waits out the rest, and reports each tick's lateness. A wake-up later than a
whole period (a stall: the process paused, the host overloaded) skips to the current period and
counts the missed steps; they are never replayed. Clock, sleep and the final wait are injected,
so the logic is tested without wall-clock time.

:func:`configure_realtime` — what a node process may do to be on time, each only where the OS
permits: SCHED_FIFO at a priority, CPU affinity, ``mlockall``, garbage-collector control
(``gc.freeze()`` after start-up, then automatic collection off: the plant collects at a safe
point after each step, :class:`GcSafePoint`, the controller and the seeker after each answer,
:class:`AnswerCollector`) and a short GIL switch interval.
It reports, one line each, what it did and what it could not do and why.
"""

from __future__ import annotations

import ctypes
import errno
import gc
import os
import sys
import time
from dataclasses import dataclass, field
from typing import Callable

from ..core.plant_loop import silence_start_after_stall  # noqa: F401 - the plant loop's stall policy, re-exported

CLOCK_MONOTONIC = 1
TIMER_ABSTIME = 1
#: Longest single sleep, so that a stop request is seen within it whatever the period.
MAX_SLEEP_NS = 50_000_000


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


def _libc():
    try:
        return ctypes.CDLL(None, use_errno=True)
    except OSError:
        return None


def absolute_sleeper() -> Callable[[int], None]:
    """``sleep_until(deadline_ns)`` on CLOCK_MONOTONIC: libc ``clock_nanosleep(TIMER_ABSTIME)``
    (the GIL is released meanwhile; EINTR resumes the same absolute deadline), or
    ``time.sleep`` of the remaining time where there is no such call."""
    libc = _libc()
    fn = getattr(libc, "clock_nanosleep", None) if libc is not None else None
    if fn is None or not sys.platform.startswith("linux"):
        def sleep_relative(deadline_ns: int) -> None:
            remaining = deadline_ns - time.monotonic_ns()
            if remaining > 0:
                time.sleep(remaining / 1e9)
        return sleep_relative
    fn.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.POINTER(_Timespec), ctypes.c_void_p]
    fn.restype = ctypes.c_int

    def sleep_until(deadline_ns: int) -> None:
        ts = _Timespec(*divmod(deadline_ns, 1_000_000_000))
        while fn(CLOCK_MONOTONIC, TIMER_ABSTIME, ctypes.byref(ts), None) == errno.EINTR:
            pass
    return sleep_until


def set_timer_slack(ns: int = 1_000) -> str:
    """Linux: the calling thread's timer slack (``prctl(PR_SET_TIMERSLACK)``; 50 µs by default for
    a normal thread, how late the kernel may end its sleeps to batch wake-ups). Any thread may
    lower its own. Returns one line saying what was done."""
    libc = _libc()
    if libc is None or not sys.platform.startswith("linux") or not hasattr(libc, "prctl"):
        return "timer slack left as it is (no prctl on this OS)"
    PR_SET_TIMERSLACK = 29
    if libc.prctl(PR_SET_TIMERSLACK, ctypes.c_ulong(ns), 0, 0, 0) != 0:
        code = ctypes.get_errno()
        return f"timer slack refused ({errno.errorcode.get(code, code)}): the kernel's default"
    return f"timer slack {ns / 1000:g} us for the loop thread (the kernel's default is 50 us)"


@dataclass(frozen=True)
class Tick:
    """One tick of a :class:`PeriodicSchedule`."""

    index: int          # step index k (counts the steps taken, not the periods elapsed)
    deadline_ns: int    # t_0 + k·Ts after any skip (CLOCK_MONOTONIC)
    now_ns: int         # when the wait ended
    missed: int         # periods skipped just before this tick (a stall), 0 normally

    @property
    def late_ns(self) -> int:
        """How late the tick is against its deadline (≥ 0; < one period after a skip)."""
        return max(0, self.now_ns - self.deadline_ns)


class PeriodicSchedule:
    """Absolute deadlines t_0 + k·Ts on a monotonic clock (see the module docstring).

    ``clock()`` returns nanoseconds; ``sleep_until(ns)`` sleeps to an absolute time (it may
    return early or late); ``wait_tick()`` is called while the final ``wake_margin_ns`` are
    waited out (default: nothing, a busy wait; the GIL is handed over at the interpreter's
    switch interval). ``should_stop()`` ends a wait early (``wait`` then returns None).
    """

    def __init__(self, period_ns: int, wake_margin_ns: int = 0, *, clock: Callable[[], int] = time.monotonic_ns,
                 sleep_until: Callable[[int], None] | None = None, wait_tick: Callable[[], None] | None = None,
                 max_sleep_ns: int = MAX_SLEEP_NS):
        if period_ns <= 0:
            raise ValueError("period_ns must be > 0")
        self.period_ns = int(period_ns)
        self.wake_margin_ns = max(0, min(int(wake_margin_ns), self.period_ns))
        self.clock = clock
        self.sleep_until = sleep_until or absolute_sleeper()
        self.wait_tick = wait_tick or (lambda: None)
        self.max_sleep_ns = max_sleep_ns
        self.origin_ns: int | None = None
        self.index = 0
        self.missed_steps = 0

    def start(self, origin_ns: int | None = None) -> None:
        """t_0 = ``origin_ns`` (default now): tick 0 is due at once."""
        self.origin_ns = self.clock() if origin_ns is None else int(origin_ns)
        self.index = 0

    def deadline_ns(self) -> int:
        """Deadline of the next tick."""
        if self.origin_ns is None:
            self.start()
        return self.origin_ns + self.index * self.period_ns

    def wait(self, should_stop: Callable[[], bool] = lambda: False) -> Tick | None:
        """Wait for the next deadline and return its :class:`Tick` (the index advances), or None
        if ``should_stop()`` became true. A wake-up a whole period or more past the deadline skips
        the periods missed: the schedule moves on to the current period and counts them."""
        deadline = self.deadline_ns()
        clock = self.clock
        wake_at = deadline - self.wake_margin_ns
        now = clock()
        while now < wake_at:
            if should_stop():
                return None
            self.sleep_until(min(wake_at, now + self.max_sleep_ns))
            now = clock()
        while now < deadline:
            self.wait_tick()
            now = clock()
        if should_stop():
            return None
        missed = (now - deadline) // self.period_ns
        if missed > 0:
            self.origin_ns += missed * self.period_ns
            self.missed_steps += missed
            deadline += missed * self.period_ns
        tick = Tick(self.index, deadline, now, int(missed))
        self.index += 1
        return tick


class GcSafePoint:
    """Garbage collection at a point of the loop chosen for it (after a step, long before the next
    deadline) instead of whenever an allocation crosses a threshold: automatic collection is off
    (``gc.disable()``) and :meth:`__call__` collects the youngest generation once it holds
    ``threshold`` objects, older ones as often as CPython would (every 10th)."""

    def __init__(self, threshold: int = 700, gc_module=gc, clock: Callable[[], int] = time.perf_counter_ns):
        self.threshold = threshold
        self.gc = gc_module
        self.clock = clock
        self.collections = 0
        self.longest_us = 0.0          # the longest collection (it is where a step or answer waits)

    def __call__(self) -> bool:
        c0, c1, c2 = self.gc.get_count()
        if c0 < self.threshold:
            return False
        started = self.clock()
        self.gc.collect(2 if c2 >= 10 else 1 if c1 >= 10 else 0)
        self.longest_us = max(self.longest_us, (self.clock() - started) / 1e3)
        self.collections += 1
        return True


class AnswerCollector:
    """Garbage collection for a node that answers an input (controller, seeker, real time): right
    after an answer is published (:meth:`answered`; the next input is a period away), never in
    the middle of one: a full collection in the controller was measured at 14.6 ms, longer than
    the period, so it made late controls. With no input for ``idle_s`` (the plant gone) the
    node's timer collects instead (:meth:`idle`), so a waiting node still frees its cycles."""

    def __init__(self, idle_s: float = 1.0, clock: Callable[[], float] = time.monotonic, point: GcSafePoint | None = None):
        self.point = point or GcSafePoint()
        self.idle_s = idle_s
        self._clock = clock
        self._last = clock()

    def answered(self) -> bool:
        self._last = self._clock()
        return self.point()

    def idle(self) -> bool:
        """For a timer every ``idle_s``: collect only if no answer came for that long."""
        if self._clock() - self._last < self.idle_s:
            return False
        return self.point()

    @property
    def collections(self) -> int:
        return self.point.collections


# -- configure_realtime --------------------------------------------------------------------------
class RealOs:
    """The calls :func:`configure_realtime` makes (a test passes a fake with the same methods)."""

    SCHED_FIFO = getattr(os, "SCHED_FIFO", 1)

    def threads(self) -> list[int]:
        try:
            return sorted(int(t) for t in os.listdir("/proc/self/task"))
        except OSError:
            return [0]

    def set_fifo(self, tid: int, priority: int) -> None:
        if not hasattr(os, "sched_setscheduler"):
            raise NotImplementedError("no sched_setscheduler on this OS")
        os.sched_setscheduler(tid, self.SCHED_FIFO, os.sched_param(priority))

    def max_fifo_priority(self) -> int:
        return os.sched_get_priority_max(self.SCHED_FIFO) if hasattr(os, "sched_get_priority_max") else 99

    def cpu_count(self) -> int:
        return os.cpu_count() or 1

    def allowed_cpus(self) -> set[int]:
        return set(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else set(range(self.cpu_count()))

    def set_affinity(self, tid: int, cpus: set[int]) -> None:
        if not hasattr(os, "sched_setaffinity"):
            raise NotImplementedError("no sched_setaffinity on this OS")
        os.sched_setaffinity(tid, cpus)

    def mlockall(self) -> None:
        libc = _libc()
        if libc is None or not hasattr(libc, "mlockall"):
            raise NotImplementedError("no mlockall on this OS")
        MCL_CURRENT, MCL_FUTURE = 1, 2
        if libc.mlockall(MCL_CURRENT | MCL_FUTURE) != 0:
            code = ctypes.get_errno()
            raise OSError(code, os.strerror(code))

    def set_switch_interval(self, seconds: float) -> float:
        before = sys.getswitchinterval()
        sys.setswitchinterval(seconds)
        return before

    def gc_freeze(self) -> int:
        gc.collect()
        gc.freeze()
        return gc.get_freeze_count()

    def gc_disable(self) -> None:
        gc.disable()


@dataclass
class RealtimeReport:
    """What :func:`configure_realtime` did: one line per measure, ``applied`` flags it worked."""

    lines: list[str] = field(default_factory=list)
    applied: dict[str, bool] = field(default_factory=dict)

    def add(self, what: str, ok: bool, line: str) -> None:
        self.applied[what] = ok
        self.lines.append(line)

    def as_dict(self) -> dict:
        return {"applied": dict(self.applied), "lines": list(self.lines)}


def _why(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.errno is not None:
        return f"{errno.errorcode.get(exc.errno, exc.errno)}: {exc.strerror}"
    return str(exc) or type(exc).__name__


def proc_stat_fields(pid: int | str = "self") -> list[str] | None:
    """The fields of ``/proc/<pid>/stat`` after the command name (field 3, the state, is
    index 0), or None where there is no such file (not Linux, or the process is gone). The name
    may hold spaces and parentheses: the fields start after its last ")"."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as fh:
            return fh.read().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None


def lower_priority(nice: int) -> str:
    """Run every thread of this process (and those it starts later, which inherit it) at
    ``nice`` (0–19, ``setpriority`` per thread: Linux keeps a nice value per thread): for a
    process that must never take the CPU from the control loop, such as the recorder of a
    real-time run, whose deep reader queues let it catch up later. One line says what was done."""
    if nice <= 0:
        return "normal priority (nice 0)"
    tids = RealOs().threads()                   # not Linux: [0], the calling thread only
    try:
        for tid in tids:
            os.setpriority(os.PRIO_PROCESS, tid, nice)
    except (OSError, AttributeError) as exc:
        return f"nice {nice} refused ({_why(exc)}): normal priority"
    return f"nice {nice} for {len(tids)} threads: the control loop's processes go first"


def configure_realtime(priority: int = 0, cpu: int = -1, lock_memory: bool = False, gc_mode: str = "freeze",
                       switch_interval: float = 0.0, loop_gc: str = "", log: Callable[[str], None] | None = None,
                       system: RealOs | None = None) -> RealtimeReport:
    """Apply the real-time measures a node asks for, each only where the OS permits, and say in
    one line each (``log``) what was done and what was refused and why; never raises for a
    refusal (the node runs on at normal priority). ``priority`` > 0: SCHED_FIFO for every thread
    of the process (threads started later inherit it); ``cpu`` ≥ 0: pin them to that CPU;
    ``lock_memory``: mlockall(MCL_CURRENT | MCL_FUTURE); ``gc_mode`` "freeze": ``gc.freeze()``
    (start-up objects are never scanned again) and, with ``loop_gc`` (where the caller collects
    instead, e.g. "after each step", for the log), automatic collection off (the caller collects
    at a safe point, :class:`GcSafePoint`); ``switch_interval`` > 0:
    ``sys.setswitchinterval``. Call it at the end of start-up."""
    system = system or RealOs()
    report = RealtimeReport()
    tids = system.threads()

    if priority > 0:
        top = system.max_fifo_priority()
        wanted = min(priority, top)
        refused = None
        done = 0
        for tid in tids:
            try:
                system.set_fifo(tid, wanted)
                done += 1
            except (OSError, NotImplementedError) as exc:
                if isinstance(exc, OSError) and exc.errno in (errno.ESRCH,):
                    continue               # a thread that ended meanwhile
                refused = exc
                break
        if refused is None:
            report.add("sched_fifo", True, f"SCHED_FIFO priority {wanted} for {done} threads")
        else:
            report.add("sched_fifo", False, f"SCHED_FIFO refused ({_why(refused)}): normal priority")
    else:
        report.add("sched_fifo", False, "SCHED_FIFO not requested (realtime.priority 0): normal priority")

    if cpu >= 0:
        allowed = system.allowed_cpus()
        if cpu not in allowed:
            report.add("affinity", False, f"CPU affinity refused (cpu {cpu} is not among the allowed CPUs "
                                          f"{sorted(allowed)}): any CPU")
        else:
            refused = None
            for tid in tids:
                try:
                    system.set_affinity(tid, {cpu})
                except (OSError, NotImplementedError) as exc:
                    if isinstance(exc, OSError) and exc.errno in (errno.ESRCH,):
                        continue
                    refused = exc
                    break
            report.add("affinity", refused is None, f"pinned to CPU {cpu}" if refused is None else
                       f"CPU affinity refused ({_why(refused)}): any CPU")
    else:
        report.add("affinity", False, "CPU affinity not requested (realtime.cpu -1): any CPU")

    if lock_memory:
        try:
            system.mlockall()
            report.add("mlockall", True, "memory locked (mlockall current and future)")
        except (OSError, NotImplementedError) as exc:
            report.add("mlockall", False, f"mlockall refused ({_why(exc)}): memory may be paged")
    else:
        report.add("mlockall", False, "memory locking not requested (realtime.lock_memory false)")

    if gc_mode == "freeze":
        frozen = system.gc_freeze()
        if loop_gc:
            system.gc_disable()
            report.add("gc", True, f"gc.freeze() of {frozen} start-up objects; automatic collection off, "
                                   f"collected {loop_gc}")
        else:
            report.add("gc", True, f"gc.freeze() of {frozen} start-up objects")
    else:
        report.add("gc", False, "garbage collector left as Python has it (realtime.gc default)")

    if switch_interval > 0:
        before = system.set_switch_interval(switch_interval)
        report.add("switch_interval", True, f"GIL switch interval {switch_interval * 1e6:g} us "
                                            f"(was {before * 1e6:g} us)")
    else:
        report.add("switch_interval", False, "GIL switch interval left at Python's default")

    if log is not None:
        for line in report.lines:
            log(f"real time: {line}")
    return report


def configure_node_realtime(node, loop_gc: str = "") -> RealtimeReport:
    """:func:`configure_realtime` with a node's ``realtime.*`` parameters, logging to its logger."""
    params = node.config.parameters
    report = configure_realtime(priority=params["realtime.priority"], cpu=params["realtime.cpu"],
                                lock_memory=params["realtime.lock_memory"], gc_mode=params["realtime.gc"],
                                switch_interval=params["realtime.switch_interval"], loop_gc=loop_gc,
                                log=node.get_logger().info)
    node.realtime_setup = report.as_dict()
    return report
