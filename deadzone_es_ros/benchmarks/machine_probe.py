"""The machine's own wake-up latency, next to the graph (``deadzone-es bench graph`` real time).

One probe process per CPU, pinned to it, at the highest SCHED_FIFO priority the OS grants (it
says when it gets none; bench graph then ties nothing to its stalls), sleeps to absolute
deadlines every ``--period-us`` on CLOCK_MONOTONIC (the plant's own sleeper) and records how
late each wake-up is. A wake-up late by more than
``--stall-us`` is a *stall*: nothing on that CPU, however high its priority, could run then —
the vCPU was descheduled by the hypervisor, or the kernel held the CPU. Each stall's start
(CLOCK_MONOTONIC, the clock every process on the machine shares) and length are kept, so the
benchmark can tell which late controls fell on one. ``/proc/stat``'s steal time of the CPU
(time the hypervisor ran something else) is read at the start and at the end.

    python -m deadzone_es_ros.benchmarks.machine_probe --cpu 0 --out probe0.json   # until SIGTERM/SIGINT
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import signal
import sys
import time

from ..ros.environment import exit_with_parent

#: Stalls kept at most (the count goes on).
MAX_STALLS = 10_000


def steal_ms(cpu: int) -> float | None:
    """Steal time of ``cpu`` so far [ms] (``/proc/stat``, 8th field), None where unknown."""
    try:
        with open("/proc/stat", encoding="ascii") as fh:
            for line in fh:
                fields = line.split()
                if fields and fields[0] == f"cpu{cpu}":
                    return int(fields[8]) * 1000.0 / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        pass
    return None


def configure_probe(cpu: int) -> tuple[list[str], int | None]:
    """This process on ``cpu`` alone, at the highest SCHED_FIFO priority granted (an rtprio limit
    may cap it below the top), no GC: what was done, and the priority (None: normal priority)."""
    from ..ros.realtime import set_timer_slack

    setup = []
    try:
        os.sched_setaffinity(0, {cpu})
        setup.append(f"pinned to CPU {cpu}")
    except (AttributeError, OSError) as exc:
        setup.append(f"not pinned ({exc})")
    granted, refusal = None, "no SCHED_FIFO on this OS"
    try:
        top, bottom = os.sched_get_priority_max(os.SCHED_FIFO), os.sched_get_priority_min(os.SCHED_FIFO)
        for priority in range(top, bottom - 1, -1):
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
                granted = priority
                break
            except OSError as exc:
                refusal = str(exc)
    except AttributeError:
        top = None
    if granted is None:
        setup.append(f"normal priority (SCHED_FIFO refused: {refusal})")
    else:
        setup.append(f"SCHED_FIFO {granted}" + ("" if granted == top else f" (the highest granted; top {top})"))
    setup.append(set_timer_slack())
    gc.disable()
    return setup, granted


def probe(cpu: int, period_ns: int, stall_ns: int, stop, setup: list[str] | None = None,
          clock=time.monotonic_ns, sleep_until=None) -> dict:
    """Sleep to t0 + k·period until ``stop()``; the lateness distribution and the stalls
    (``clock``, ``sleep_until``: CLOCK_MONOTONIC and the plant's absolute sleeper unless given)."""
    from ..core.summary import Histogram
    from ..ros.realtime import absolute_sleeper

    sleep_until = sleep_until or absolute_sleeper()
    lateness = Histogram(width=1.0, bins=100_000)
    stalls: list[tuple[int, int]] = []
    stall_count = 0
    steal_start = steal_ms(cpu)
    start = clock()
    deadline = start + period_ns
    while not stop():
        sleep_until(deadline)
        now = clock()
        late = now - deadline
        lateness.add(late / 1e3)
        if late > stall_ns:
            stall_count += 1
            if len(stalls) < MAX_STALLS:
                stalls.append((deadline, late))
        # the next deadline after now: a stall is not replayed as a burst of wake-ups
        deadline += period_ns * max(1, (now - deadline) // period_ns + 1)
    steal_end = steal_ms(cpu)
    return {"cpu": cpu, "setup": setup or [], "period_us": period_ns / 1e3, "stall_us": stall_ns / 1e3,
            "seconds": (clock() - start) / 1e9,
            "lateness_us": lateness.distribution((50, 90, 99, 99.9, 99.99)),
            "stall_count": stall_count, "stalls": stalls, "histogram": lateness.sparse(),
            "steal_ms": None if steal_start is None or steal_end is None else steal_end - steal_start}


def _say(line: str) -> None:
    """One line on stderr; a benchmark that died took the pipe's reading end along, and the
    result file is still to be written (a broken pipe must not end the probe)."""
    try:
        print(line, file=sys.stderr, flush=True)
    except OSError:
        pass


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="machine_probe", description=__doc__.splitlines()[0])
    parser.add_argument("--cpu", type=int, required=True)
    parser.add_argument("--period-us", type=float, default=1000.0)
    parser.add_argument("--stall-us", type=float, default=1000.0)
    parser.add_argument("--out", required=True)
    args = parser.parse_args(argv)
    if args.cpu < 0 or args.period_us <= 0 or args.stall_us <= 0:
        print("machine_probe: error: --cpu must be >= 0, --period-us and --stall-us > 0", file=sys.stderr)
        return 2
    stopping = []
    for signum in (signal.SIGTERM, signal.SIGINT):
        signal.signal(signum, lambda *_: stopping.append(True))
    exit_with_parent()          # a benchmark that dies takes its probes along (before the FIFO set-up)
    setup, priority = configure_probe(args.cpu)
    _say(f"machine_probe: CPU {args.cpu}: {'; '.join(setup)}")
    result = probe(args.cpu, int(args.period_us * 1e3), int(args.stall_us * 1e3), lambda: bool(stopping), setup)
    result["fifo_priority"] = priority
    try:
        with open(args.out, "w", encoding="utf-8") as fh:
            json.dump(result, fh)
    except OSError as exc:
        _say(f"machine_probe: error: cannot write '{args.out}': {exc.strerror or exc}")
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
