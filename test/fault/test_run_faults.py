"""``drillstring run`` with faults (real processes): a child killed is named with how it died, the others go on
(unless the plant died) and the exit status is non-zero; SIGINT stops every child and finishes bag and .rrd."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import time
from pathlib import Path

from rosutil import Processes, executable, wait_for
from test_launcher import children_of, run_env


def test_controller_killed_is_named_and_the_plant_goes_on(tmp_path):
    env = run_env()
    log = open(tmp_path / "run.log", "w+")
    proc = subprocess.Popen([executable("drillstring"), "run", "fig12", "--clock", "realtime", "--duration", "6"],
                            env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        pid = wait_for(lambda: children_of(proc.pid).get("pid_node"), 30.0, what="pid_node started")
        wait_for(lambda: re.search(r"t = +[1-9]", Path(log.name).read_text()) or time.sleep(0.1), 30.0,
                 what="the run under way")
        os.kill(pid, signal.SIGKILL)
        code = proc.wait(timeout=60)
    finally:
        Processes.stop(proc)
    out = Path(log.name).read_text()
    assert code == 1, out
    assert "pid was killed by SIGKILL" in out
    assert "the others go on" in out
    assert re.search(r"heard \d+ states .*t = 0 \.\. 6 s", out), out  # the plant ran to the end
    assert "error: pid was killed by SIGKILL" in out.splitlines()[-1]


def test_sigint_stops_everything_and_prints_a_summary(tmp_path):
    env = run_env()
    log = open(tmp_path / "run.log", "w+")
    bag_dir, rrd = tmp_path / "bag", tmp_path / "run.rrd"
    proc = subprocess.Popen([executable("drillstring"), "run", "fig12", "--clock", "realtime", "--duration", "100",
                             "--record", str(bag_dir), "--rerun", str(rrd)],
                            env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        wait_for(lambda: re.search(r"t = +[1-9]", Path(log.name).read_text()) or time.sleep(0.1), 30.0,
                 what="the run under way")
        kids = children_of(proc.pid)
        assert {"plant_node", "pid_node", "recorder", "rerun_bridge"} <= set(kids)
        proc.send_signal(signal.SIGINT)
        code = proc.wait(timeout=30)
    finally:
        Processes.stop(proc)
    out = Path(log.name).read_text()
    assert code == 130
    assert "summary (fig12, realtime)" in out and "interrupted; all processes stopped" in out
    for pid in kids.values():
        assert not Path(f"/proc/{pid}").exists() or "zombie" in Path(f"/proc/{pid}/status").read_text()
    # the bag and the Rerun recording are finished, not left for repair
    from drillstring_sim.bag import read_metadata
    from drillstring_sim.rerun_log import is_complete, read_rrd

    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in read_metadata(bag_dir)["topics_with_message_count"]}
    assert counts["/drillstring/joint_states"] >= 100, counts
    assert is_complete(rrd) and len(read_rrd(rrd)["velocities/omega_b"][0]) >= 100


def test_plant_killed_stops_the_run_names_it_and_keeps_the_bag(tmp_path):
    env = run_env()
    log = open(tmp_path / "run.log", "w+")
    bag_dir = tmp_path / "bag"
    proc = subprocess.Popen([executable("drillstring"), "run", "fig12", "--clock", "realtime", "--duration", "100",
                             "--record", str(bag_dir)],
                            env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        wait_for(lambda: re.search(r"t = +[1-9]", Path(log.name).read_text()) or time.sleep(0.1), 30.0,
                 what="the run under way")
        kids = children_of(proc.pid)
        os.kill(kids["plant_node"], signal.SIGKILL)
        code = proc.wait(timeout=60)
    finally:
        Processes.stop(proc)
    out = Path(log.name).read_text()
    assert code == 1, out
    assert "plant was killed by SIGKILL" in out and "; stopping" in out
    assert "error: plant was killed by SIGKILL" in out.splitlines()[-1]
    for pid in kids.values():  # the others were stopped, not left running
        assert not Path(f"/proc/{pid}").exists() or "zombie" in Path(f"/proc/{pid}/status").read_text()
    # the recorder was stopped properly: a finished bag with the states before the kill
    from drillstring_sim.bag import read_metadata

    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in read_metadata(bag_dir)["topics_with_message_count"]}
    assert counts["/drillstring/joint_states"] >= 100, counts
