"""The node processes: ``plant``, ``controller``, ``extremum_seeker`` and ``recorder``."""
