"""Faults between the nodes: controller killed, plant killed, non-finite state (real processes)."""

from __future__ import annotations

import os
import signal
import time

import numpy as np

from drillstring_sim.cases import load_case
from drillstring_sim.offline import simulate_case
from rosutil import Processes, wait_for
from test_nodes import Listener, node_env, pid_argv, plant_argv


def _diag(listener, **expect):
    def check():
        with listener.lock:
            return any(all(d.get(k) == v for k, v in expect.items()) for d in listener.diagnostics[-1:])
    return check


def test_lockstep_controller_killed_then_back(tmp_path):
    env = node_env()
    listener = Listener(env)
    try:
        with Processes(env, tmp_path) as procs:
            procs.start("plant", plant_argv("clock_mode:=lockstep", "rate_hz:=100.0", "command_timeout_s:=0.3"))
            pid = procs.start("pid", pid_argv())
            wait_for(lambda: listener.last_t() >= 40.0, 60.0, interval=0.05, what="40 s simulated")
            os.kill(pid.pid, signal.SIGKILL)
            pid.wait()
            t_kill = listener.last_t()
            # reported, then the plant goes on at real-time pace with the fallback (motor torque 0)
            wait_for(_diag(listener, controller_lost="true", fallback_active="true"), 10.0,
                     what="diagnostics: controller lost, fallback active")
            with listener.lock:
                level = listener.diagnostics[-1]["_level"]
            assert level == 1  # WARN
            t0, w0 = listener.last_t(), time.monotonic()
            wait_for(lambda: listener.last_t() >= t0 + 1.0, 10.0, what="plant keeps publishing")
            rtf = (listener.last_t() - t0) / (time.monotonic() - w0)
            assert 0.5 < rtf < 2.0, f"fallback runs at real-time pace, not {rtf:.2f}"
            data = listener.array()
            after = data[data[:, 0] > t_kill + 0.5]
            assert len(after) and np.all(after[:, 5] == 0.0), "command_fallback=zero: T_m = 0"
            assert "controller lost" in procs.log("plant")
            # a controller returns: lockstep resumes (fast again, no fallback)
            procs.start("pid2", pid_argv())
            wait_for(_diag(listener, controller_lost="false", fallback_active="false"), 20.0,
                     what="diagnostics: controller back")
            t1, w1 = listener.last_t(), time.monotonic()
            wait_for(lambda: listener.last_t() >= t1 + 10.0, 20.0, what="lockstep again")
            assert (listener.last_t() - t1) / (time.monotonic() - w1) > 3.0
            assert "are back: resuming" in procs.log("plant")
    finally:
        listener.close()


def test_plant_killed_pid_freezes_and_restarts_cleanly(tmp_path):
    env = node_env()
    listener = Listener(env)
    try:
        with Processes(env, tmp_path) as procs:
            plant = procs.start("plant", plant_argv("clock_mode:=lockstep", "rate_hz:=100.0"))
            procs.start("pid", pid_argv("state_timeout_s:=0.3"))
            wait_for(lambda: listener.last_t() >= 10.0, 60.0, what="10 s simulated")
            os.kill(plant.pid, signal.SIGKILL)
            plant.wait()
            wait_for(lambda: "integrator frozen" in procs.log("pid"), 10.0, what="PID: integrator frozen")
            with listener.lock:
                listener.states.clear()
            with listener.lock:
                listener.diagnostics.clear()
            procs.start("plant2", plant_argv("clock_mode:=lockstep", "rate_hz:=100.0", "start_paused:=true"))
            listener.resume_when_connected(subscribers=2)
            wait_for(lambda: listener.last_t() >= 5.0 and listener.array()[0, 0] == 0.0, 60.0,
                     what="5 s of the new run")
            assert "controller reset" in procs.log("pid")
    finally:
        listener.close()
    # the restarted closed loop is a clean run from t = 0: equal to the offline closed loop
    data = listener.array()
    data = data[data[:, 0] <= 5.0 + 1e-9]
    ref = simulate_case(load_case("fig12"), 5.0)
    assert len(data) == len(ref.t)
    np.testing.assert_allclose(data[:, 5], ref.T_m, rtol=0, atol=1e-6)
    np.testing.assert_allclose(data[:, 2], ref.omega_r, rtol=0, atol=1e-9)


def test_non_finite_state_stops_integration_and_is_reported(tmp_path):
    env = node_env()
    listener = Listener(env, controller=lambda row: 1e308)
    try:
        with Processes(env, tmp_path) as procs:
            procs.start("plant", plant_argv("clock_mode:=lockstep", "rate_hz:=100.0", "max_torque_nm:=1.0e+308",
                                            "J_r:=1.0e-300"))  # overflows within a few steps
            wait_for(_diag(listener, _level=2), 30.0, what="diagnostics level ERROR")
            with listener.lock:
                d = [x for x in listener.diagnostics if x["_level"] == 2][-1]
            assert "non-finite" in d["_message"] and "t=" in d["_message"]
            n = len(listener.states)
            t_last = listener.last_t()
            deadline = time.monotonic() + 1.0
            wait_for(lambda: time.monotonic() > deadline, 2.0)
            assert listener.last_t() == t_last and len(listener.states) == n, "integration stopped"
            assert np.all(np.isfinite(listener.array())), "only finite states were published"
            assert float(d["sim_time_s"]) == t_last
            assert "non-finite" in procs.log("plant") and "Traceback" not in procs.log("plant")
    finally:
        listener.close()
