"""A service call survives a lost answer: a fake clock and scripted servers that drop or delay answers."""

from __future__ import annotations

import pytest

from drillstring_sim.ros.service_call import call, resend_until_answered


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t

    def sleep(self, s: float) -> None:
        self.t += s


class Future:
    def __init__(self, clock: FakeClock, answer_at: float | None, answer) -> None:
        self.clock, self.answer_at, self.answer = clock, answer_at, answer

    def done(self) -> bool:
        return self.answer_at is not None and self.clock() >= self.answer_at

    def result(self):
        return self.answer if self.done() else None


class Server:
    """Answers request k after ``latency`` s, or never when k is in ``lost``; counts what it acted on."""

    def __init__(self, clock: FakeClock, lost=(), latency: float = 0.05) -> None:
        self.clock, self.lost, self.latency = clock, set(lost), latency
        self.requests = 0

    def send(self) -> Future:
        k = self.requests
        self.requests += 1
        answer_at = None if k in self.lost else self.clock() + self.latency
        return Future(self.clock, answer_at, f"answer {k}")


def run(server: Server, clock: FakeClock, **kw):
    return resend_until_answered(server.send, clock=clock, pump=clock.sleep, **kw)


def test_an_answered_request_is_sent_once():
    clock = FakeClock()
    server = Server(clock)
    r = run(server, clock, timeout_s=10.0, resend_after_s=2.0)
    assert (r.response, r.sent, r.reason) == ("answer 0", 1, "answered")
    assert clock.t < 0.1


@pytest.mark.parametrize("lost", [{0}, {0, 1}, {0, 1, 2}])
def test_a_lost_answer_makes_it_send_again_until_one_comes(lost):
    clock = FakeClock()
    server = Server(clock, lost=lost)
    r = run(server, clock, timeout_s=10.0, resend_after_s=2.0)
    assert r.answered and r.response == f"answer {len(lost)}" and r.sent == len(lost) + 1
    assert 2.0 * len(lost) <= clock.t < 2.0 * len(lost) + 0.1  # one re-send every resend_after_s


def test_a_late_answer_to_an_earlier_copy_counts():
    clock = FakeClock()
    server = Server(clock, latency=2.5)  # slower than resend_after_s: the first copy's answer still counts
    r = run(server, clock, timeout_s=10.0, resend_after_s=2.0)
    assert r.response == "answer 0" and r.sent == 2 and clock.t == pytest.approx(2.5, abs=0.02)


def test_no_answer_at_all_ends_at_the_timeout():
    clock = FakeClock()
    server = Server(clock, lost=range(100))
    r = run(server, clock, timeout_s=7.0, resend_after_s=2.0)
    assert not r.answered and r.reason == "no answer" and r.sent == 4  # at 0, 2, 4, 6 s
    assert 7.0 <= clock.t < 7.1


def test_a_request_that_acts_once_is_never_sent_again_and_done_if_ends_the_wait():
    clock = FakeClock()
    server = Server(clock, lost={0})
    r = run(server, clock, timeout_s=10.0, resend_after_s=None, done_if=lambda: clock.t >= 0.5)
    assert (r.response, r.sent, r.reason) == (None, 1, "done") and server.requests == 1
    r = run(Server(clock, lost={0}), clock, timeout_s=3.0, resend_after_s=None)
    assert (r.sent, r.reason) == (1, "no answer")


class FakeClient:
    def __init__(self, ready_after_polls: int, server: Server) -> None:
        self.polls, self.ready_after, self.server = 0, ready_after_polls, server

    def service_is_ready(self) -> bool:
        self.polls += 1
        return self.polls > self.ready_after

    def call_async(self, request):
        assert request == "req"
        return self.server.send()


def test_call_waits_for_the_service_and_reports_one_that_never_comes():
    clock = FakeClock()
    server = Server(clock, lost={0})
    r = call(FakeClient(5, server), "req", timeout_s=10.0, pump=clock.sleep, clock=clock)
    assert r.response == "answer 1" and r.sent == 2
    r = call(FakeClient(10**9, Server(clock)), "req", timeout_s=1.0, pump=clock.sleep, clock=clock)
    assert (r.response, r.sent, r.reason) == (None, 0, "not available")
