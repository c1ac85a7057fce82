"""Paths of the repository's configuration files, for tests."""

import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PHYSICAL = os.path.join(ROOT, "config", "physical.yaml")
CLMOESP = os.path.join(ROOT, "config", "clmoesp.yaml")


def ros_domain(offset: int) -> int:
    """A ROS domain (1–101) for a test's own processes: the run's ROS_DOMAIN_ID shifted by
    ``offset``, so tests of one run never share a domain and two runs rarely collide."""
    base = int(os.environ.get("ROS_DOMAIN_ID", "0") or 0)
    return 1 + (base + offset) % 101
