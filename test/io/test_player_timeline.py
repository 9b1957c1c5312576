"""The player's bag-time/wall-time mapping (pure Python, fake clock): rate, pause, play_next."""

from __future__ import annotations

import threading

from hypothesis import given, settings
from hypothesis import strategies as st

from drillstring_sim.ros.player_node import Timeline


class FakeClock:
    def __init__(self):
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def test_rate_scales_bag_time_and_pause_holds_it():
    clock = FakeClock()
    tl = Timeline(5_000_000_000, rate=2.0, now=clock)
    clock.t += 1.0
    assert tl.bag_now() == 7_000_000_000  # 1 s of wall at rate 2
    tl.set_paused(True)
    clock.t += 10.0
    assert tl.bag_now() == 7_000_000_000
    tl.set_paused(False)
    tl.set_rate(0.5)
    clock.t += 2.0
    assert tl.bag_now() == 8_000_000_000
    tl.jump(1)
    assert tl.bag_now() == 1


def test_play_next_releases_one_message_while_paused():
    clock = FakeClock()
    tl = Timeline(0, rate=1.0, paused=True, now=clock)
    stop = threading.Event()
    assert tl.request_next()  # paused: accepted
    assert tl.wait_until(3_000_000_000, stop)  # released although bag time is far ahead
    assert tl.bag_now() == 3_000_000_000  # the paused clock moved to that message
    done = []
    t = threading.Thread(target=lambda: done.append(tl.wait_until(4_000_000_000, stop)))
    t.start()
    t.join(0.3)
    assert t.is_alive()  # no further message without a request
    stop.set()
    t.join(2)
    assert done == [False]
    tl.set_paused(False)
    assert not tl.request_next()  # only while paused


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(["wait", "rate", "pause", "resume"]),
                          st.floats(0.01, 10.0)), max_size=30))
def test_bag_time_never_goes_back_and_moves_at_the_rate(ops):
    clock = FakeClock()
    tl = Timeline(0, rate=1.0, now=clock)
    last = tl.bag_now()
    for op, x in ops:
        before, rate, paused = tl.bag_now(), tl.rate, tl.paused
        if op == "wait":
            clock.t += x
            expected = before if paused else before + x * rate * 1e9
            assert abs(tl.bag_now() - expected) <= 2
        elif op == "rate":
            tl.set_rate(x)
        elif op == "pause":
            tl.set_paused(True)
        else:
            tl.set_paused(False)
        now = tl.bag_now()
        assert now >= last - 1
        last = now
