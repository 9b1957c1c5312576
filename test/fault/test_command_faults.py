"""Bad commands from a controller (real processes): a non-finite command is rejected, counted on /diagnostics,
the last valid command holds; an over-limit command is clamped and reported; the bag keeps what was sent."""

from __future__ import annotations

import math

import numpy as np
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float64

from drillstring_sim import interfaces as ifc
from drillstring_sim.io.bag import BagReader
from fault.test_node_faults import _bag_states
from rosutil import Processes, executable, wait_for
from test_nodes import Listener, node_env, plant_argv


def test_test_local_controller_bad_commands_rejected_clamped_and_recorded(tmp_path):
    """A controller written against docs/interfaces.md alone: P on the turntable speed, plus a NaN and an
    over-limit command: rejected (last valid holds) and clamped, counted on /diagnostics, all in the bag."""
    setpoint, gain = 6.0, 3000.0
    bad = {0.5: math.nan, 0.8: 1e9}  # stamp -> bad command sent instead

    def control(row):
        t = round(row[0], 6)
        return bad.get(t, gain * (setpoint - row[2]))

    env = node_env()
    listener = Listener(env, controller=control)
    out = tmp_path / "bag"
    try:
        with Processes(env, tmp_path) as procs:
            rec = procs.start("recorder", [executable("recorder"), "-o", str(out)])
            procs.start("plant", plant_argv("clock_mode:=lockstep", "rate_hz:=100.0", "W_ob:=0.0",
                                            "max_torque_nm:=40000.0", "start_paused:=true"))
            listener.resume_when_connected(subscribers=2, command_subscribers=2)  # + the recorder, the plant
            wait_for(lambda: listener.last_t() >= 30.0, 60.0, what="30 s simulated")
            wait_for(lambda: any(d["rejected_commands"] == "1" and d["clamped_commands"] == "1"
                                 for d in listener.diagnostics), 10.0, what="diagnostics counting bad commands")
            with listener.lock:
                d = listener.diagnostics[-1]
            assert d["_level"] == 1 and "1 command(s) rejected, 1 clamped" in d["_message"]
            log = procs.log("plant")
            assert "rejected non-finite torque command nan" in log and "clamped to" in log
            plant_stop = [p for n, p, _ in procs.procs if n == "plant"][0]
            Processes.stop(plant_stop)
            assert Processes.stop(rec, timeout=20.0) == 0
    finally:
        listener.close()
    data = listener.array()
    sent = dict((round(t, 6), u) for t, u in listener.sent)
    t = np.round(data[:, 0], 6)
    # the effort published with state k+1 is the command answered to state k (clamped, or the last valid)
    for k in range(1, len(t)):
        u = sent[t[k - 1]]
        if math.isnan(u):
            u = sent[t[k - 2]]
        expected = math.copysign(min(abs(u), 40000.0), u)
        assert data[k, 5] == expected, f"T_m at t={t[k]}"
    # frictionless: P control settles where (c_r + c_b)·ω = K·(Ω − ω)
    expected_w = gain * setpoint / (gain + 325.0 + 38.64)
    assert abs(data[-1, 2] - expected_w) < 0.01 * expected_w
    # the bag holds every command as sent (the bad ones too) and every state
    cmds = [deserialize_message(m.data, Float64).data for m in BagReader(out).messages([ifc.TORQUE_CMD])]
    assert sum(math.isnan(u) for u in cmds) == 1 and cmds.count(1e9) == 1
    recorded = _bag_states(out)
    assert set(np.round(recorded[:, 0], 6)) >= set(t)
