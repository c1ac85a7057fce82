"""Benchmarks printed by ``deadzone-es bench`` (ratios measured in one run, not timed tests)."""
