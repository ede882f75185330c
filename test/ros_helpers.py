"""A node of the test process spun on a thread, on a domain of the test's choosing."""

from __future__ import annotations

import threading

import rclpy
from rclpy.executors import SingleThreadedExecutor


class SpinningNode:
    """An rclpy node in its own context, spun in a daemon thread until :meth:`close`.

    Subclasses create their subscriptions on ``self.node`` in ``__init__`` after calling
    ``super().__init__``; the callbacks run on the spinning thread.
    """

    def __init__(self, name: str, domain: int) -> None:
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = rclpy.create_node(name, context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self._stop = False
        self.thread = threading.Thread(target=self._spin, daemon=True)

    def start(self) -> None:
        """Start spinning (call once the subscriptions exist)."""
        self.thread.start()

    def _spin(self) -> None:
        while not self._stop and self.ctx.ok():
            self.ex.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        """Stop spinning and shut the context down."""
        self._stop = True
        self.thread.join(timeout=5)
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)
