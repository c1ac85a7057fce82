"""Launch-free orchestration: :class:`~.graph.Graph` starts, watches and stops the node processes."""
