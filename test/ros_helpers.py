"""A node of the test process spun on a thread, on a domain of the test's choosing."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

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


def call_answered(client: Any, request: Any, wait: Callable[[], None], timeout: float = 20.0,
                  resend_after: float | None = 2.0) -> Any:
    """Call a service and return the first answer, resending the request until one comes.

    Why the resend: a service server answers through a writer matched to the client's response
    reader, and rmw_fastrtps only waits briefly for that match before it drops the response
    (ros2/rmw_fastrtps#390). ``wait_for_service`` sees the match from the client's side only, so
    a call made while the server is still discovering the client is never answered; on a loaded
    2-core machine that happened to the first call of a freshly started node. Only requests that
    may be repeated may be resent; pass ``resend_after=None`` for the others (a lifecycle
    transition) and make sure the server has answered that client once before.

    Parameters
    ----------
    client : rclpy.client.Client
    request : the service request
    wait : callable
        Called between checks; it keeps the caller's executor (and the test's graph) going.
    timeout : float
        Give up after this long [s] (wall clock).
    resend_after : float or None
        Resend the request when no answer came in this long [s]; None sends once.
    """
    assert client.wait_for_service(timeout_sec=timeout), f"{client.srv_name} not available"
    futures = [client.call_async(request)]
    sent = start = time.monotonic()
    try:
        while True:
            for fut in futures:
                if fut.done():
                    return fut.result()
            now = time.monotonic()
            assert now - start < timeout, f"{client.srv_name}: no answer after {timeout:g} s"
            if resend_after is not None and now - sent >= resend_after:
                futures.append(client.call_async(request))
                sent = now
            wait()
    finally:
        for fut in futures:
            if not fut.done():
                client.remove_pending_request(fut)
