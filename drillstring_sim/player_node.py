"""``player``: replay a rosbag2 MCAP bag onto its topics.

    ros2 run drillstring player BAG [--rate R] [--loop] [--topics T ...] [--start-offset S] [--clock [HZ]]
    drillstring play BAG ...                            (the same)

Messages are published as the recorded CDR bytes, at the recorded (log =
receive) times scaled by ``--rate``, each topic with the reliability and
durability its publishers offered when it was recorded.  A reliable topic
keeps all unacknowledged messages (KEEP_ALL): when a reliable subscriber falls
behind (a recorder at a high ``--rate``), the publisher's history fills and
publishing waits until it acknowledges (at most ``--ack-timeout`` s per
message), so the player plays slower than asked instead of overwriting
messages the subscriber has not got (keep-last 1000 did, silently).
``--wait-for-acks K`` also waits every K messages of a topic until every
subscriber acknowledged them (tighter, but each wait lasts until the
middleware's next heartbeat).  At the end (also after Ctrl-C) the player waits,
at most ``--ack-timeout`` s, until every subscriber acknowledged everything,
then names by topic what was not acknowledged and what it did not publish,
and the achieved rate if it fell behind the requested one (docs/bags.md,
"Replaying faster than the subscribers").  ``--clock HZ`` publishes
``/clock`` from bag time (default 40 Hz, as ``ros2 bag play --clock``) so
nodes with ``use_sim_time`` run against the replay; the bag's own ``/clock``
topic is then not replayed.  Without ``--clock`` a recorded ``/clock`` (the
plant's simulation time) is replayed like any other topic.

Run-time control, as rosbag2's player services (node ``/drillstring/player``)::

    ros2 service call /drillstring/player/pause std_srvs/srv/Trigger
    ros2 service call /drillstring/player/resume std_srvs/srv/Trigger
    ros2 service call /drillstring/player/toggle_paused std_srvs/srv/Trigger
    ros2 service call /drillstring/player/is_paused std_srvs/srv/Trigger   # success = paused
    ros2 service call /drillstring/player/play_next std_srvs/srv/Trigger   # one message, while paused
    ros2 param set /drillstring/player rate 2.0                            # change the rate
"""

from __future__ import annotations

import argparse
import math
import sys
import threading
import time

from drillstring_sim import interfaces
from drillstring_sim.bag import BagError, BagReader
from drillstring_sim.errors import DrillstringError
from drillstring_sim.node_args import parse_tool_args

DEPTH = 1000  # history of a best-effort topic (a reliable one keeps all until acknowledged)


def build_parser(prog: str = "player") -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=prog, description="Replay a rosbag2 MCAP bag (directory or .mcap file) onto its topics "
        "with the recorded timing and QoS.",
        epilog="Pause/resume: services ~/pause, ~/resume, ~/toggle_paused, ~/is_paused, ~/play_next "
               "(std_srvs/Trigger) "
               "of node /drillstring/player; rate: 'ros2 param set /drillstring/player rate R'. "
               "ROS arguments go after --ros-args.")
    p.add_argument("bag", help="bag directory or .mcap file")
    p.add_argument("-r", "--rate", type=float, default=1.0, help="playback speed factor (default 1.0)")
    p.add_argument("-l", "--loop", action="store_true", help="start again at the end")
    p.add_argument("--topics", nargs="+", metavar="TOPIC", default=None, help="replay only these topics")
    p.add_argument("--exclude-topics", nargs="+", metavar="TOPIC", default=None,
                   help="replay every topic but these")
    p.add_argument("--start-offset", type=float, default=0.0, metavar="S",
                   help="skip the first S seconds of the bag")
    p.add_argument("--playback-duration", type=float, default=0.0, metavar="S",
                   help="play only S seconds of bag time (0: to the end)")
    p.add_argument("--clock", type=float, nargs="?", const=40.0, default=0.0, metavar="HZ",
                   help="publish /clock from bag time at HZ (default 40 Hz when given)")
    p.add_argument("-d", "--delay", type=float, default=0.0, metavar="S",
                   help="wait S seconds after creating the publishers (lets subscribers connect)")
    p.add_argument("--start-paused", action="store_true", help="start paused (resume with ~/resume)")
    p.add_argument("--wait-for-subscribers", type=float, default=0.0, metavar="S",
                   help="before playing, wait up to S seconds until every replayed topic has a subscriber")
    p.add_argument("--wait-for-acks", type=int, default=0, metavar="K",
                   help="every K messages of a reliable topic, wait until every subscriber acknowledged them "
                        "(0: never, the default; slow: each wait lasts until the next heartbeat, up to 3 s)")
    p.add_argument("--ack-timeout", type=float, default=30.0, metavar="S",
                   help="longest wait for subscribers' acknowledgements: per message while playing (then it "
                        "is given up), per --wait-for-acks wait, and before exiting (default 30 s)")
    return p


def _check_args(args) -> None:
    if not (math.isfinite(args.rate) and args.rate > 0):
        raise DrillstringError(f"--rate={args.rate!r}: must be a finite number > 0")
    for name in ("start_offset", "delay", "clock", "playback_duration", "wait_for_subscribers", "ack_timeout"):
        v = getattr(args, name)
        if not (math.isfinite(v) and v >= 0):
            raise DrillstringError(f"--{name.replace('_', '-')}={v!r}: must be a finite number >= 0")
    if args.clock > 1000:
        raise DrillstringError(f"--clock={args.clock!r}: at most 1000 Hz")
    if args.wait_for_acks < 0:
        raise DrillstringError(f"--wait-for-acks={args.wait_for_acks!r}: must be >= 0 (0: never)")


class Timeline:
    """Bag time ↔ wall time with pause and rate changes (thread-safe, pure Python)."""

    def __init__(self, bag_start_ns: int, rate: float, paused: bool = False, now=time.monotonic):
        self._now = now
        self.cond = threading.Condition()
        self.rate = rate
        self.paused = paused
        self._wall0 = now()
        self._bag0 = bag_start_ns
        self.next_requested = 0
        self._paused_s = 0.0  # wall time spent paused (before the current pause)
        self._paused_at = self._wall0

    def bag_now(self) -> int:
        with self.cond:
            if self.paused:
                return self._bag0
            return self._bag0 + int((self._now() - self._wall0) * self.rate * 1e9)

    def _reanchor(self) -> None:
        b = self.bag_now()
        self._wall0, self._bag0 = self._now(), b

    def set_rate(self, rate: float) -> None:
        with self.cond:
            self._reanchor()
            self.rate = rate
            self.cond.notify_all()

    def set_paused(self, paused: bool) -> None:
        with self.cond:
            if paused != self.paused:
                self._reanchor()
                if paused:
                    self._paused_at = self._now()
                else:
                    self._paused_s += self._now() - self._paused_at
                self.paused = paused
                self._reanchor()
            self.cond.notify_all()

    def paused_s(self) -> float:
        """Wall time spent paused so far."""
        with self.cond:
            return self._paused_s + (self._now() - self._paused_at if self.paused else 0.0)

    def request_next(self) -> bool:
        """While paused: let one more message through (rosbag2's play_next)."""
        with self.cond:
            if not self.paused:
                return False
            self.next_requested += 1
            self.cond.notify_all()
            return True

    def jump(self, bag_ns: int) -> None:
        with self.cond:
            self._wall0, self._bag0 = self._now(), bag_ns
            self.cond.notify_all()

    def wait_until(self, bag_ns: int, stop: threading.Event) -> bool:
        """Block until bag time reaches ``bag_ns`` (False if ``stop`` was set)."""
        with self.cond:
            while not stop.is_set():
                if not self.paused:
                    lag = (bag_ns - self.bag_now()) / 1e9 / self.rate
                    if lag <= 0:
                        return True
                    self.cond.wait(min(lag, 0.1))
                elif self.next_requested:
                    self.next_requested -= 1
                    self._bag0 = max(self._bag0, bag_ns)  # the paused clock moves to this message
                    return True
                else:
                    self.cond.wait(0.1)
            return False


def make_node(reader: BagReader, args, stop: threading.Event):
    from rcl_interfaces.msg import SetParametersResult
    from rclpy.duration import Duration
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from std_srvs.srv import Trigger

    from drillstring_sim.recorder_node import get_message

    class Player(Node):
        def __init__(self):
            super().__init__("player", namespace=interfaces.NAMESPACE)
            self.declare_parameter("rate", float(args.rate))
            self.add_on_set_parameters_callback(self._on_params)
            log = self.get_logger()
            selected = set(args.topics) if args.topics else set(reader.topics)
            selected -= set(args.exclude_topics or [])
            for t in sorted(selected - set(reader.topics)):
                log.warning(f"topic {t} is not in the bag")
            if args.clock and interfaces.CLOCK in selected:
                log.info("--clock: the bag's own /clock topic is not replayed")
                selected.discard(interfaces.CLOCK)
            self.pubs = {}
            reliable = []
            for name in sorted(selected & set(reader.topics)):
                info = reader.topics[name]
                try:
                    msg_type = get_message(info.type)
                except (ImportError, AttributeError, ValueError):
                    log.warning(f"topic {name}: message type {info.type} not installed, not replayed")
                    continue
                qos = self._qos(info.offered_qos)
                self.pubs[name] = self.create_publisher(msg_type, name, qos)
                if qos.reliability == ReliabilityPolicy.RELIABLE:
                    reliable.append(name)
            self.topics = set(self.pubs)
            # per reliable topic: messages published since every subscriber last acknowledged all (an
            # upper bound of the unacknowledged ones); messages given up (no room for --ack-timeout s,
            # then none until everything is acknowledged: the topics stalled meanwhile)
            self.unacked = dict.fromkeys(reliable, 0)
            self.dropped: dict[str, int] = {}
            self.stalled: set[str] = set()
            self.blocked_s = 0.0  # wall time spent waiting for subscribers
            self.bag_s = self.wall_s = self.late_s = 0.0  # bag time played, wall time playing, behind schedule
            self.acked_after_s: float | None = None  # after the end: until every subscriber had everything
            self.start_ns = reader.start_ns + int(args.start_offset * 1e9)
            self.end_ns = self.start_ns + int(args.playback_duration * 1e9) if args.playback_duration else None
            self.timeline = Timeline(self.start_ns, args.rate, paused=args.start_paused)
            self.published = 0
            self.error: str | None = None
            self.clock_pub = None
            if args.clock:
                self.clock_pub = self.create_publisher(Clock, interfaces.CLOCK, 10)
                self.create_timer(1.0 / args.clock, self._publish_clock)
            for srv, fn in (("pause", self._pause), ("resume", self._resume),
                            ("toggle_paused", self._toggle), ("is_paused", self._is_paused),
                            ("play_next", self._play_next)):
                self.create_service(Trigger, f"~/{srv}", fn)

        @staticmethod
        def _qos(offered) -> QoSProfile:
            reliable = bool(offered) and all(q.reliability == "reliable" for q in offered) or not offered
            latched = bool(offered) and all(q.durability == "transient_local" for q in offered)
            return QoSProfile(history=HistoryPolicy.KEEP_ALL if reliable else HistoryPolicy.KEEP_LAST, depth=DEPTH,
                              reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                              durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)

        def _on_params(self, params):
            for p in params:
                if p.name == "rate":
                    v = p.value
                    if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
                        return SetParametersResult(successful=False,
                                                   reason=f"rate={v!r}: must be a finite number > 0")
                    self.timeline.set_rate(float(v))
                    self.get_logger().info(f"Playback rate {float(v)}")
            return SetParametersResult(successful=True)

        def _publish_clock(self):
            ns = self.timeline.bag_now()
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = divmod(ns, 10**9)
            self.clock_pub.publish(msg)

        def _pause(self, _req, resp):
            self.timeline.set_paused(True)
            resp.success, resp.message = True, "paused"
            return resp

        def _resume(self, _req, resp):
            self.timeline.set_paused(False)
            resp.success, resp.message = True, "playing"
            return resp

        def _toggle(self, _req, resp):
            self.timeline.set_paused(not self.timeline.paused)
            resp.success, resp.message = True, "paused" if self.timeline.paused else "playing"
            return resp

        def _play_next(self, _req, resp):
            resp.success = self.timeline.request_next()
            resp.message = "next message released" if resp.success else "not paused: call ~/pause first"
            return resp

        def _is_paused(self, _req, resp):
            resp.success = self.timeline.paused
            resp.message = "paused" if self.timeline.paused else "playing"
            return resp

        def wait_acked(self, topic: str, timeout: float, stop: threading.Event | None = None) -> bool:
            """Wait until every reliable subscriber of ``topic`` acknowledged everything published on it
            (at most ``timeout`` s; returns early, False, once ``stop`` is set)."""
            deadline = time.monotonic() + timeout
            while True:
                left = deadline - time.monotonic()
                if self.pubs[topic].wait_for_all_acked(Duration(nanoseconds=int(min(max(left, 0.0), 0.1) * 1e9))):
                    self.unacked[topic] = 0
                    return True
                if left <= 0 or (stop is not None and stop.is_set()):
                    return False

        def _publish(self, topic: str, data: bytes) -> None:
            """Publish one message, paced to the reliable subscribers: while the history is full of
            messages one has not acknowledged, Fast DDS blocks (100 ms) and fails; retried for at most
            --ack-timeout s, then the message is given up and counted, and so is every further one of
            the topic until its subscribers acknowledged everything.  --wait-for-acks waits here too."""
            t0 = time.monotonic()
            if topic in self.stalled:
                if not self.pubs[topic].wait_for_all_acked(Duration(nanoseconds=0)):
                    self.dropped[topic] += 1
                    return
                self.stalled.discard(topic)
            try:
                while True:
                    try:
                        self.pubs[topic].publish(data)
                        break
                    except _rclpy.RCLError:
                        if stop.is_set():
                            return
                        if time.monotonic() - t0 >= args.ack_timeout:
                            self.dropped[topic] = self.dropped.get(topic, 0) + 1
                            self.stalled.add(topic)
                            return
                self.published += 1
                if topic in self.unacked:
                    self.unacked[topic] += 1
                    if args.wait_for_acks and self.unacked[topic] >= args.wait_for_acks:
                        self.wait_acked(topic, args.ack_timeout, stop)
            finally:
                dt = time.monotonic() - t0
                if dt > 0.001:  # a publish takes microseconds: longer is waiting for a subscriber
                    self.blocked_s += dt

        def play(self) -> None:
            """Playback thread: publish every selected message at its time; loops if asked."""
            t0, paused0 = time.monotonic(), self.timeline.paused_s()
            try:
                while not stop.is_set():
                    self.timeline.jump(self.start_ns)
                    last, late = None, 0
                    try:
                        for m in reader.messages(self.topics, start_ns=self.start_ns):
                            if self.end_ns is not None and m.log_time_ns > self.end_ns:
                                break
                            if not self.timeline.wait_until(m.log_time_ns, stop):
                                return
                            self._publish(m.topic, m.data)
                            last, late = m.log_time_ns, self.timeline.bag_now() - m.log_time_ns
                    finally:
                        if last is not None:  # this round: bag time played, how far behind its schedule
                            self.bag_s += (last - self.start_ns) / 1e9
                            self.late_s += max(late, 0) / 1e9 / self.timeline.rate
                    if not args.loop:
                        return
            except BagError as exc:
                self.error = str(exc)
            finally:
                self.wall_s = time.monotonic() - t0 - (self.timeline.paused_s() - paused0)
                stop.set()

        def report(self, cut: threading.Event) -> list[str]:
            """At the end: wait (at most --ack-timeout, or until ``cut`` is set) until every subscriber
            acknowledged everything; warnings for what was not (by topic), and for a rate not held."""
            deadline = time.monotonic() + args.ack_timeout
            pending = [t for t, n in self.unacked.items() if n]
            missing = {t: self.unacked[t] for t in pending
                       if not self.wait_acked(t, max(deadline - time.monotonic(), 0.0), cut)}
            self.acked_after_s = None if missing else time.monotonic() - deadline + args.ack_timeout
            lines = []
            if missing:
                when = "when a signal cut the wait short" if cut.is_set() else f"within {args.ack_timeout} s of the end"
                lines.append(f"not acknowledged by every subscriber {when} (lost to them): "
                             + ", ".join(f"{t} (some of its last {n} messages)" for t, n in missing.items()))
            if self.dropped:
                lines.append(f"not published (a subscriber made no room for {args.ack_timeout} s, then until it "
                             "acknowledged everything; lost to every subscriber): "
                             + ", ".join(f"{t} ({n} messages)" for t, n in self.dropped.items()))
            scheduled = self.wall_s - self.late_s
            if self.bag_s > 0 and scheduled > 0 and self.wall_s > 1.05 * scheduled:
                lines.append(f"could not hold rate {self.timeline.rate:g}: achieved {self.bag_s / self.wall_s:.3g} "
                             f"({self.late_s:.2f} s behind schedule at the end; waited {self.blocked_s:.2f} s in all "
                             "for subscribers to acknowledge)")
            return lines

    return Player()


def main(argv: list[str] | None = None, prog: str = "player") -> int:
    from rclpy.executors import SingleThreadedExecutor

    from drillstring_sim.node_runtime import init_ros, shutdown, stop_on_signals

    argv, args = parse_tool_args(build_parser(prog).parse_args, prog, argv)
    try:
        _check_args(args)
        reader = BagReader(args.bag)
    except DrillstringError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    interrupted = threading.Event()
    status = init_ros(prog, [prog, *argv])
    if status is not None:
        return status
    stop, old = stop_on_signals(interrupted)  # stop: also set when playback ends
    node = None
    try:
        node = make_node(reader, args, stop)
        log = node.get_logger()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        t_delay = time.monotonic() + args.delay
        while time.monotonic() < t_delay and not stop.is_set():
            executor.spin_once(timeout_sec=0.02)
        t_wait = time.monotonic() + args.wait_for_subscribers
        while args.wait_for_subscribers and not stop.is_set() and time.monotonic() < t_wait:
            missing = [t for t, p in node.pubs.items() if p.get_subscription_count() == 0]
            if not missing:
                break
            executor.spin_once(timeout_sec=0.02)
        else:
            if args.wait_for_subscribers and not stop.is_set():
                log.warning(f"no subscriber after {args.wait_for_subscribers} s on: {', '.join(missing)}")
        end_ns = reader.end_ns if node.end_ns is None else min(reader.end_ns, node.end_ns)
        dur = (end_ns - node.start_ns) / 1e9
        log.info(f"Playing '{reader.path}': {len(node.pubs)} topics, {max(dur, 0):.3f} s of bag time "
                 f"at rate {args.rate}" + (", looping" if args.loop else ""))
        thread = threading.Thread(target=node.play, name="playback", daemon=True)
        thread.start()
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.05)
        thread.join(timeout=2.0)
        was_interrupted = interrupted.is_set()
        interrupted.clear()  # a (further) signal now cuts the wait for acknowledgements short
        for line in node.report(cut=interrupted):
            log.warning(line)
        if node.error:
            print(f"{prog}: error: {node.error}", file=sys.stderr)
            return 2
        rate = f", achieved rate {node.bag_s / node.wall_s:.3g}" if node.wall_s > 0 and node.bag_s > 0 else ""
        log.info(f"Playback {'interrupted' if was_interrupted else 'finished'}: "
                 f"{node.published} messages published in {node.wall_s:.2f} s ({node.bag_s:.3f} s of bag time"
                 f"{rate}, requested {node.timeline.rate:g})"
                 + ("" if node.acked_after_s is None else f"; all acknowledged {node.acked_after_s:.2f} s later"))
        return 0
    finally:
        shutdown(node, old)


if __name__ == "__main__":
    sys.exit(main())
