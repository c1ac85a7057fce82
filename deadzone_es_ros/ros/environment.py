"""Environment variables between an orchestrator and the node processes it starts (no rclpy import)."""

#: The orchestrating process whose death ends the node (see :mod:`.lifecycle`).
PARENT_PID_ENV = "DEADZONE_ES_PARENT_PID"
#: A directory where a node writes ``<node>.report.json`` at exit (what its ``report()`` returns).
REPORT_DIR_ENV = "DEADZONE_ES_REPORT_DIR"
#: Written by the recorder into the report directory every flush: ``{topic: messages received}``,
#: so an orchestrator can keep the publishers alive until the recorder has caught up.
RECORDER_PROGRESS_FILE = "recorder.progress.json"
#: graph_container's option (before --ros-args) for in-process delivery between its nodes.
INTRA_PROCESS_FLAG = "--use-intra-process-comms"
