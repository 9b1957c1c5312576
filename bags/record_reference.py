"""Record the reference bags of ``bags/`` from the real nodes (plant, PID, recorder).

    .venv/bin/python bags/record_reference.py [fig2] [fig12]

* ``fig12``: plant + PID node in lockstep (deterministic closed loop), 150 s;
* ``fig2``: plant alone (open loop, prescribed turntable velocity 5 rad/s),
  paced at ``real_time_factor`` 5, 100 s.

Both at the plant's 100 Hz control rate (``joint_states`` and, for fig12,
``torque_cmd`` at 100 Hz); the per-quantity Float64 topics, ``bit/stuck`` and
``/clock`` decimated to 10 Hz; zstd chunk compression.  The plant starts
paused; it is resumed once the recorder has subscribed to every topic, and
paused again when its clock reaches the case's duration, then everything is
stopped with SIGINT (the recorder finishes the bag).
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
CASES = {
    "fig12": {"duration_s": 150.0, "controller": True,
              "plant": ["-p", "clock_mode:=lockstep"]},
    "fig2": {"duration_s": 100.0, "controller": False,
             "plant": ["-p", "clock_mode:=realtime", "-p", "real_time_factor:=5.0"]},
}
DECIMATE = ["-p", "quantities_rate_hz:=10.0", "-p", "clock_rate_hz:=10.0"]


def call(node, client, what: str) -> None:
    import rclpy
    from std_srvs.srv import Trigger

    if not client.wait_for_service(timeout_sec=30.0):
        raise SystemExit(f"service {what} not available")
    future = client.call_async(Trigger.Request())
    rclpy.spin_until_future_complete(node, future, timeout_sec=10.0)
    if not future.done() or not future.result().success:
        raise SystemExit(f"service {what} failed")


def record(name: str, out_dir: Path) -> Path:
    import rclpy
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from std_srvs.srv import Trigger

    spec = CASES[name]
    out = out_dir / name
    if out.exists():
        shutil.rmtree(out)
    env = dict(os.environ, ROS_DOMAIN_ID=str(150 + len(name)), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONUNBUFFERED="1")
    params = str(REPO / "config" / f"{name}.yaml")
    log_dir = out_dir / ".logs"
    log_dir.mkdir(exist_ok=True)
    procs = []

    def start(tag, argv):
        log = open(log_dir / f"{name}-{tag}.log", "w")
        procs.append((subprocess.Popen(argv, env=env, stdout=log, stderr=subprocess.STDOUT,
                                       start_new_session=True), log))
        return procs[-1][0]

    expected = 15 if spec["controller"] else 14
    rec = start("recorder", [str(BIN / "recorder"), "-o", str(out), "--compression", "zstd",
                             "--realtime-priority", "20"])
    # plant and PID at lower CPU priority: on a loaded machine the recorder must keep up with them
    start("plant", ["nice", "-n", "10", str(BIN / "plant_node"), "--ros-args", "--params-file", params,
                    "-p", "start_paused:=true", *DECIMATE, *spec["plant"]])
    os.environ.update(ROS_DOMAIN_ID=env["ROS_DOMAIN_ID"], ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    rclpy.init()
    node = Node("reference_bag_recorder")
    sim_t = [0.0]
    node.create_subscription(Clock, "/clock", lambda m: sim_t.__setitem__(0, m.clock.sec + m.clock.nanosec * 1e-9),
                             10)
    try:
        deadline = time.monotonic() + 60
        rec_log = log_dir / f"{name}-recorder.log"

        def wait_subscribed(n):
            while rec_log.read_text().count("Subscribed to topic") < n:
                if time.monotonic() > deadline:
                    raise SystemExit(f"recorder did not subscribe to {n} topics:\n{rec_log.read_text()}")
                rclpy.spin_once(node, timeout_sec=0.1)

        # the PID starts once the recorder has the plant's topics: its first state is then the
        # plant's lockstep hand-shake re-publication of t=0, which the recorder gets too
        wait_subscribed(14)
        if spec["controller"]:
            start("pid", ["nice", "-n", "10", str(BIN / "pid_node"), "--ros-args", "--params-file", params])
        wait_subscribed(expected)
        call(node, node.create_client(Trigger, "/drillstring/plant/resume"), "resume")
        t0 = time.monotonic()
        while sim_t[0] < spec["duration_s"]:
            rclpy.spin_once(node, timeout_sec=0.1)
            if time.monotonic() - t0 > 1200:
                raise SystemExit("run did not finish in 20 min")
        call(node, node.create_client(Trigger, "/drillstring/plant/pause"), "pause")
        print(f"{name}: {spec['duration_s']} s simulated in {time.monotonic() - t0:.1f} s")
    finally:
        node.destroy_node()
        rclpy.shutdown()
        for proc, log in procs:  # recorder first: it takes what is queued, then finishes the bag
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
            log.close()
    if rec.returncode != 0:
        raise SystemExit(f"recorder exited with {rec.returncode}")
    return out


def main(argv: list[str]) -> int:
    names = argv or list(CASES)
    for name in names:
        if name not in CASES:
            print(f"record_reference: unknown case {name!r} (one of {', '.join(CASES)})", file=sys.stderr)
            return 2
    out_dir = Path(__file__).resolve().parent
    for name in names:
        out = record(name, out_dir)
        print(subprocess.run([str(BIN / "drillstring"), "bag", "info", str(out)], capture_output=True,
                             text=True).stdout)
    shutil.rmtree(out_dir / ".logs", ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
