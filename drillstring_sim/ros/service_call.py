"""One service call that survives a lost answer: the request is sent again until an answer comes.

Why: a server's answer is dropped when the middleware has not yet matched the client's response reader
when the server sends it (Fast DDS waits 100 ms for that match, then logs "failed to send response ...
client will not receive response"). ``service_is_ready()`` only says the *request* path is matched, so
a client created just before its call, on a loaded machine, can wait forever for an answer that was
sent into nothing. Sending the same request again once the match is complete gets the answer.

That is right only for an idempotent request (get or set parameters, pause, resume, reset); a request
that must act once (the plant's ``step``) passes ``resend_after_s=None`` and, to see that it acted
though its answer was lost, ``done_if``.

The loop is plain Python over a ``send`` callable and a ``clock``/``pump`` pair, so it is tested with a
fake clock and scripted answers; :func:`call` binds it to an rclpy client.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Callable


@dataclass
class CallResult:
    """The answer (``None`` when there is none), how many requests were sent and why it ended."""

    response: Any
    sent: int
    reason: str  # "answered", "done" (done_if held), "not available", "no answer"

    @property
    def answered(self) -> bool:
        return self.response is not None


def resend_until_answered(send: Callable[[], Any], timeout_s: float, resend_after_s: float | None = 2.0,
                          done_if: Callable[[], bool] | None = None, clock: Callable[[], float] = time.monotonic,
                          pump: Callable[[float], None] = time.sleep, poll_s: float = 0.01) -> CallResult:
    """Call ``send()`` (it returns a future with ``done()``/``result()``); send again every ``resend_after_s``
    s without an answer, until one of the sent requests is answered, ``done_if()`` holds or ``timeout_s``
    passes. An answer to any copy counts. ``pump(s)`` waits (or spins the client's node) for up to ``s``."""
    start = clock()
    futures = [send()]
    last_sent = start
    while True:
        for future in futures:
            if future.done() and future.result() is not None:
                return CallResult(future.result(), len(futures), "answered")
        if done_if is not None and done_if():
            return CallResult(None, len(futures), "done")
        now = clock()
        if now - start >= timeout_s:
            return CallResult(None, len(futures), "no answer")
        if resend_after_s is not None and now - last_sent >= resend_after_s:
            futures.append(send())
            last_sent = now
        pump(poll_s)


def wait_until_ready(client, timeout_s: float, clock: Callable[[], float] = time.monotonic,
                     pump: Callable[[float], None] = time.sleep, poll_s: float = 0.02) -> bool:
    """True once ``client.service_is_ready()``; False after ``timeout_s``."""
    deadline = clock() + timeout_s
    while not client.service_is_ready():
        if clock() > deadline:
            return False
        pump(poll_s)
    return True


def call(client, request, timeout_s: float = 10.0, resend_after_s: float | None = 2.0,
         done_if: Callable[[], bool] | None = None, pump: Callable[[float], None] = time.sleep,
         clock: Callable[[], float] = time.monotonic) -> CallResult:
    """Call an rclpy ``client`` whose node is spun elsewhere (a thread; or pass ``pump`` that spins it):
    wait for the service, then :func:`resend_until_answered`. ``timeout_s`` bounds each of the two waits."""
    if not wait_until_ready(client, timeout_s, clock, pump):
        return CallResult(None, 0, "not available")
    return resend_until_answered(lambda: client.call_async(request), timeout_s, resend_after_s, done_if,
                                 clock, pump)
