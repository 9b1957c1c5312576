"""The main job end to end: `drillstring run fig12 --record --rerun` gives a bag with every state once on every
per-state topic and a command for each, counted with rosbags (a reader of its own), and says so itself."""

from __future__ import annotations

import subprocess

import pytest

from drillstring_sim import interfaces as ifc
from rosutil import ros_env
from test_start_order import PER_STATE, _counts

pytestmark = pytest.mark.ros


def test_fig12_run_records_every_message_once(tmp_path):
    bag, rrd = tmp_path / "bag", tmp_path / "fig12.rrd"
    from rosutil import executable

    out = subprocess.run([executable("drillstring"), "run", "fig12", "--record", str(bag), "--rerun", str(rrd)],
                         env=ros_env(), capture_output=True, text=True, timeout=600)
    print(out.stdout[-3000:], out.stderr[-3000:])
    assert out.returncode == 0, out.stderr
    assert "bag verified: 210014 messages on 14 topics" in out.stdout
    counts = _counts(bag)
    assert {t: counts.get(t, 0) for t in (*PER_STATE, ifc.JOINT_COMMAND)} == dict.fromkeys(
        (*PER_STATE, ifc.JOINT_COMMAND), 15001)
    assert rrd.stat().st_size > 1_000_000
    assert "integrator frozen" not in out.stderr  # a finished run ends quietly
