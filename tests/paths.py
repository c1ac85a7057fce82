"""Paths of the repository's configuration files, ROS domains and waiting, for tests."""

import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PHYSICAL = os.path.join(ROOT, "config", "physical.yaml")
CLMOESP = os.path.join(ROOT, "config", "clmoesp.yaml")

#: Deadline for anything a test waits for (matching, a message, a log line, a process exit):
#: generous, so that a slow or loaded host only makes the suite slower, never red.
DEADLINE_S = 30.0


def ros_domain(offset: int) -> int:
    """A ROS domain (1–101) for a test's own processes: the run's ROS_DOMAIN_ID shifted by
    ``offset``, so tests of one run never share a domain and two runs rarely collide."""
    base = int(os.environ.get("ROS_DOMAIN_ID", "0") or 0)
    return 1 + (base + offset) % 101


def wait_for(condition, timeout: float = DEADLINE_S, what: str = "condition", poll: float = 0.02):
    """Poll ``condition()`` until it returns something true (returned); fail the test after
    ``timeout`` seconds. For events only: never to let wall time pass."""
    import pytest

    from deadzone_es_ros.ros.orchestration.processes import wait_until

    try:
        return wait_until(condition, timeout, what, poll)
    except TimeoutError as exc:
        reason = str(exc)
    pytest.fail(reason)
