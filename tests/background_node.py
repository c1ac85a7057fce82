"""A test's own rclpy node: its own context (no signal handlers), spun on a thread of its own."""

import threading


class BackgroundNode:
    """``self.node`` in a context of its own on ``domain_id``; create its entities, then
    :meth:`start` spins it on a daemon thread until :meth:`close`."""

    def __init__(self, name: str, domain_id: int, **node_options):
        import rclpy
        from rclpy.signals import SignalHandlerOptions

        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(name, context=self.context, **node_options)
        self.executor = self.thread = None

    def start(self) -> None:
        from rclpy.executors import SingleThreadedExecutor

        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except Exception:  # noqa: BLE001 - the context was shut down by close()
            pass

    def close(self, timeout_s: float = 5.0) -> None:
        if self.executor is not None:
            self.executor.shutdown(timeout_sec=timeout_s)
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.context)
        if self.thread is not None:
            self.thread.join(10.0)
