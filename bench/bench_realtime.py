#!/usr/bin/env python3
"""Soft real time and lockstep speed of plant_node + pid_node (two processes), side by side.

Realtime (fig12, rate_hz 1000, ``--seconds`` of wall time each, default 60, statistics reset after a
2 s warm-up):
step-time jitter p50/p99/max (lateness of each step start against its
deadline), late-step fraction (a step that starts more than one period late),
closed-loop latency (plant publishes state k -> the PID's command for it
arrives, p50/p99; a command that arrives in time is applied at the next
step, one period after the stamp) and CPU per node, for the events executor
and the single-threaded executor, and with SCHED_FIFO (``realtime_priority``)
when the machine allows it.

Lockstep: real-time factor of the closed loop at 1 kHz and 100 Hz (simulated
seconds / wall seconds between the handshake and the pause at the end, from
the plant's own log stamps), per executor.

    .venv/bin/python bench/bench_realtime.py [--seconds 60] [--quick]
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
FIG12 = str(REPO / "config" / "fig12.yaml")
TARGETS = {"p99 jitter": "< 0.5 ms", "late steps": "< 0.1 %", "lockstep 1 kHz": ">= 3", "lockstep 100 Hz": ">= 20"}
_domain = iter(range(200, 233))  # apart from the test suites' ids


def env_for_run() -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(next(_domain))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_LOCALHOST_ONLY", None)
    env["PYTHONUNBUFFERED"] = "1"
    return env


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


class Diagnostics:
    """Keeps the plant's latest /diagnostics values (a passive listener: no joint_states)."""

    def __init__(self, env):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.node import Node

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=int(env["ROS_DOMAIN_ID"]))
        self.node = Node("bench_diagnostics", context=self.context)
        self.last: dict[str, str] = {}
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on, 10)
        from rclpy.executors import SingleThreadedExecutor

        from std_srvs.srv import Trigger

        self.reset_client = self.node.create_client(Trigger, "/drillstring/plant/reset_statistics")
        self.ex = SingleThreadedExecutor(context=self.context)
        self.ex.add_node(self.node)
        self.stop = False
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while not self.stop and self.context.ok():
            self.ex.spin_once(timeout_sec=0.1)

    def _on(self, m):
        for s in m.status:
            if s.name == "/drillstring/plant":
                self.last = {kv.key: kv.value for kv in s.values}

    def reset_statistics(self):
        from std_srvs.srv import Trigger

        from drillstring_sim.ros import service_call

        if not service_call.call(self.reset_client, Trigger.Request(), 10.0).answered:  # sent again if lost
            raise RuntimeError("no answer from /drillstring/plant/reset_statistics")

    def close(self):
        self.stop = True
        self.thread.join(5)
        self.ex.remove_node(self.node)
        self.ex.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()
        self.context.destroy()


def start(argv, env, log):
    return subprocess.Popen(argv, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)


def stop(proc):
    from drillstring_sim.ros.supervision import stop as supervised_stop

    supervised_stop(proc, 5.0)


def realtime(seconds: float, executor: str, priority: int, extra: tuple[str, ...] = ()) -> dict:
    env = env_for_run()
    diag = Diagnostics(env)
    with tempfile.TemporaryDirectory() as tmp:
        plant_log, pid_log = open(Path(tmp) / "plant.log", "w+"), open(Path(tmp) / "pid.log", "w+")
        plant = start([str(BIN / "plant_node"), "--ros-args", "--params-file", FIG12, "-p", "clock_mode:=realtime",
                       "-p", "rate_hz:=1000.0", "-p", f"executor:={executor}", "-p",
                       f"realtime_priority:={priority}", *[a for p in extra for a in ("-p", p)]], env, plant_log)
        pid = start([str(BIN / "pid_node"), "--ros-args", "--params-file", FIG12, "-p",
                     f"realtime_priority:={priority}"], env, pid_log)
        try:
            deadline = time.monotonic() + 30
            while int(diag.last.get("commands_on_time", "0")) == 0:
                if time.monotonic() > deadline or plant.poll() is not None:
                    raise RuntimeError("plant and PID did not connect: " + Path(plant_log.name).read_text()[-400:])
                time.sleep(0.1)
            time.sleep(2.0)  # warm-up, then statistics from zero
            diag.reset_statistics()
            c0 = (cpu_seconds(plant.pid), cpu_seconds(pid.pid))
            w0 = time.monotonic()
            time.sleep(seconds)
            c1 = (cpu_seconds(plant.pid), cpu_seconds(pid.pid))
            w1 = time.monotonic()
            time.sleep(1.2)  # one more diagnostics message (cumulative statistics)
            d = dict(diag.last)
        finally:
            stop(pid)
            stop(plant)
            diag.close()
    wall = w1 - w0
    steps = int(d["steps"])
    on_time, stale = int(d["commands_on_time"]), int(d["commands_stale"])
    return {
        "jitter_p50_ms": float(d["step_jitter_p50_ms"]), "jitter_p99_ms": float(d["step_jitter_p99_ms"]),
        "jitter_max_ms": float(d["step_jitter_max_ms"]), "late_pct": 100.0 * float(d["late_step_fraction"]),
        "rtt_p50_ms": float(d["command_round_trip_p50_ms"]), "rtt_p99_ms": float(d["command_round_trip_p99_ms"]),
        "on_time_pct": 100.0 * on_time / max(1, on_time + stale), "steps": steps,
        "cpu_plant_pct": 100.0 * (c1[0] - c0[0]) / wall, "cpu_pid_pct": 100.0 * (c1[1] - c0[1]) / wall,
    }


_STAMP = re.compile(r"\[(\d+\.\d+)\] \[drillstring\.plant\]: (.*)")


def lockstep(rate_hz: float, sim_s: float, executor: str, extra: tuple[str, ...] = (), priority: int = 0) -> float:
    env = env_for_run()
    with tempfile.TemporaryDirectory() as tmp:
        log_path = Path(tmp) / "plant.log"
        plant_log = open(log_path, "w+")
        plant = start([str(BIN / "plant_node"), "--ros-args", "--params-file", FIG12, "-p", "clock_mode:=lockstep",
                       "-p", f"rate_hz:={rate_hz}", "-p", f"pause_at_s:={sim_s}", "-p", f"executor:={executor}",
                       "-p", f"realtime_priority:={priority}", *[a for p in extra for a in ("-p", p)]],
                      env, plant_log)
        pid = start([str(BIN / "pid_node"), "--ros-args", "--params-file", FIG12, "-p",
                     f"realtime_priority:={priority}"], env, subprocess.DEVNULL)
        try:
            deadline = time.monotonic() + 60 + 10 * sim_s
            while "paused at t=" not in log_path.read_text():
                if time.monotonic() > deadline or plant.poll() is not None:
                    raise RuntimeError("lockstep run did not finish: " + log_path.read_text()[-400:])
                time.sleep(0.1)
        finally:
            stop(pid)
            stop(plant)
        t_start = t_end = None
        for line in log_path.read_text().splitlines():
            m = _STAMP.search(line)
            if not m:
                continue
            if "stepping from t=0" in m.group(2):
                t_start = float(m.group(1))
            elif "paused at t=" in m.group(2):
                t_end = float(m.group(1))
    return sim_s / (t_end - t_start)


def timer_baseline(seconds: float, executor: str) -> dict:
    """Lateness of a plain rclpy 1 kHz timer callback (what a timer-driven plant loop would get)."""
    code = f"""
import time, rclpy
from rclpy.node import Node
rclpy.init()
node = Node("bench_timer")
if {executor!r} == "events":
    from rclpy.experimental import EventsExecutor
    ex = EventsExecutor()
else:
    from rclpy.executors import SingleThreadedExecutor
    ex = SingleThreadedExecutor()
ex.add_node(node)
starts = []
node.create_timer(0.001, lambda: starts.append(time.monotonic()))
t0 = time.monotonic()
while time.monotonic() - t0 < {seconds}:
    ex.spin_once(timeout_sec=0.1)
late = sorted(max(0.0, (b - a) - 0.001) for a, b in zip(starts, starts[1:]))
n = len(late)
print(late[n // 2] * 1e3, late[int(n * 0.99)] * 1e3, late[-1] * 1e3, 100.0 * sum(x > 0.001 for x in late) / n, n)
"""
    out = subprocess.run([sys.executable, "-c", code], env=env_for_run(), capture_output=True, text=True,
                         timeout=seconds + 60).stdout.split()
    p50, p99, mx, late, n = map(float, out)
    return {"p50": p50, "p99": p99, "max": mx, "late_pct": late, "n": n}


def sleep_floor(seconds: float) -> dict:
    """The machine's own floor: a bare Python loop (no ROS) sleeping to absolute 1 kHz deadlines.

    Lateness as the plant counts it: a step that starts more than one period after its deadline is late.
    """
    code = f"""
import time
period, t0 = 0.001, time.monotonic()
k, late = 0, []
while time.monotonic() - t0 < {seconds}:
    deadline = t0 + (k + 1) * period
    rem = deadline - time.monotonic()
    if rem > 0:
        time.sleep(rem)
    late.append(time.monotonic() - deadline)
    k += 1
late.sort()
n = len(late)
print(late[n // 2] * 1e3, late[int(n * 0.99)] * 1e3, late[-1] * 1e3, 100.0 * sum(x > period for x in late) / n, n)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=seconds + 60).stdout.split()
    p50, p99, mx, late, n = map(float, out)
    return {"p50": p50, "p99": p99, "max": mx, "late_pct": late, "n": n}


def priority_allowed() -> bool:
    try:
        pid = os.fork()
    except OSError:
        return False
    if pid == 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
            os._exit(0)
        except OSError:
            os._exit(1)
    return os.waitpid(pid, 0)[1] == 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="wall seconds per realtime run (default 60)")
    ap.add_argument("--quick", action="store_true", help="10 s realtime runs, shorter lockstep runs")
    ap.add_argument("--repeats", type=int, default=3, help="realtime runs (with the sleep-loop floor) for the median")
    args = ap.parse_args(argv)
    seconds = 10.0 if args.quick else args.seconds
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())} on {os.cpu_count()} cores")
    print(f"targets: {TARGETS}")
    print("\nlockstep closed loop (plant + pid_node), real-time factor = simulated s / wall s")
    for executor in ("events", "single_threaded"):
        for rate, sim_s in ((1000.0, 10.0 if args.quick else 30.0), (100.0, 60.0 if args.quick else 150.0)):
            rtf = lockstep(rate, sim_s, executor)
            print(f"  {executor:<16} {rate:6g} Hz  {sim_s:5g} s simulated: RTF {rtf:6.2f}", flush=True)
    print(f"\nrealtime at 1 kHz with pid_node, {seconds:g} s each")
    header = (f"  {'variant':<28} {'p50 ms':>7} {'p99 ms':>7} {'max ms':>7} {'late %':>7} {'rtt p50':>8} "
              f"{'rtt p99':>8} {'on time %':>9} {'cpu plant':>9} {'cpu pid':>8}")
    print(header)
    variants = [("events", 0), ("single_threaded", 0)]
    if priority_allowed():
        variants.append(("events", 50))
    for executor, prio in variants:
        r = realtime(seconds, executor, prio)
        name = f"{executor}{', SCHED_FIFO 50' if prio else ''}"
        print(f"  {name:<28} {r['jitter_p50_ms']:7.3f} {r['jitter_p99_ms']:7.3f} {r['jitter_max_ms']:7.2f} "
              f"{r['late_pct']:7.3f} {r['rtt_p50_ms']:8.3f} {r['rtt_p99_ms']:8.3f} {r['on_time_pct']:9.2f} "
              f"{r['cpu_plant_pct']:8.1f}% {r['cpu_pid_pct']:7.1f}%", flush=True)
    print(f"\nrepeats, events executor, normal scheduling, each followed by the machine's floor: a bare Python "
          f"1 kHz sleep loop (no ROS), {seconds:g} s")
    plant_late, floor_late = [], []
    for i in range(args.repeats):
        r = realtime(seconds, "events", 0)
        f = sleep_floor(seconds)
        plant_late.append(r["late_pct"])
        floor_late.append(f["late_pct"])
        print(f"  run {i + 1}: plant late {r['late_pct']:.3f} %, p99 {r['jitter_p99_ms']:.3f} ms | sleep loop late "
              f"{f['late_pct']:.3f} %, p99 {f['p99']:.3f} ms, max {f['max']:.1f} ms | plant/floor late ratio "
              f"{r['late_pct'] / f['late_pct'] if f['late_pct'] else float('inf'):.2f}", flush=True)
    med = sorted(plant_late)[len(plant_late) // 2]
    med_floor = sorted(floor_late)[len(floor_late) // 2]
    print(f"  median: plant late {med:.3f} % (target < 0.1 %), sleep loop {med_floor:.3f} %")
    print(f"\nbaseline: a plain rclpy timer at 1 kHz (interval beyond 1 ms), {seconds:g} s, no ROS traffic")
    for executor in ("events", "single_threaded"):
        r = timer_baseline(seconds, executor)
        print(f"  {executor:<16} p50 {r['p50']:.3f} ms  p99 {r['p99']:.3f} ms  max {r['max']:.2f} ms  "
              f"intervals > 2 ms: {r['late_pct']:.3f} %  ({r['n']:.0f} callbacks, {r['n'] / seconds:.0f}/s)",
              flush=True)
    print(f"\nload average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
