"""Paths of the repository's configuration files, for tests."""

import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PHYSICAL = os.path.join(ROOT, "config", "physical.yaml")
CLMOESP = os.path.join(ROOT, "config", "clmoesp.yaml")
