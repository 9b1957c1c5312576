"""The drill-string plant as a ROS 2 node (``/drillstring/plant``): entry point, parameters, ``--help``.

The node class is :class:`drillstring_sim.ros.plant_ros.PlantNode`, imported once ``--help`` is answered
(``--help`` stays instant). A thin shell around the core: every :class:`PlantParameters` and
:class:`PlantSettings` field is a ROS parameter, the state is advanced once
per control period by :func:`drillstring_sim.core.integrator.advance` (the same
function the offline :func:`~drillstring_sim.core.simulation.simulate` uses), and
each period's state is published on the topics of
:mod:`drillstring_sim.interfaces`.  The contract is ``docs/interfaces.md``.

Clocking (parameter ``clock_mode``):

* ``realtime``: a monotonic deadline loop paces the steps at
  ``rate_hz × real_time_factor`` of the wall clock; incoming commands are
  handled while waiting for the next deadline; late steps are counted.
* ``lockstep``: after publishing state k the plant waits for its answer (a command
  stamped with k's stamp, or the first plain command after it:
  :mod:`drillstring_sim.ros.plant_loop`), then integrates step k+1.  A closed loop
  is deterministic and runs as fast as the round trip allows.

The loop is a plain ``while`` around ``executor.spin_once()``: rclpy timers
are too coarse and jittery at 1 kHz (see ``bench/bench_realtime.py``).

Run ``plant_node --help`` for the parameters.
"""

from __future__ import annotations

import gc
import math
import sys

from drillstring_sim import interfaces as ifc
from drillstring_sim.core.errors import ParameterError
from drillstring_sim.core.parameters import DESCRIPTIONS as MODEL_DESCRIPTIONS
from drillstring_sim.core.parameters import UNITS as MODEL_UNITS
from drillstring_sim.core.parameters import PlantParameters
from drillstring_sim.core.plant_settings import CHOICES, PlantSettings
from drillstring_sim.ros.node_args import check_user_args
from drillstring_sim.ros.node_runtime import (check_priority, default_localhost_discovery, init_ros, make_executor,
                                          set_priority, shutdown, stop_on_signals)

SETTING_DESCRIPTIONS = {
    "drive_mode": ("torque: turntable driven by a motor torque; velocity: prescribed turntable speed", ""),
    "torque_nm": ("open-loop motor torque until the first torque command arrives", "N·m"),
    "velocity_rad_s": ("open-loop turntable velocity until the first velocity command arrives", "rad/s"),
    "rate_hz": ("control and publication rate (one integration period = 1/rate_hz)", "Hz"),
    "max_step_s": ("longest RK4 sub-step inside one control period", "s"),
    "clock_mode": ("realtime: paced by the wall clock; lockstep: waits for a command after each state", ""),
    "real_time_factor": ("simulated seconds per wall-clock second in realtime mode", "1"),
    "command_timeout_s": ("wall-clock silence after which command_fallback applies", "s"),
    "command_fallback": ("zero: motor torque (or velocity) 0 on timeout; hold: keep the last command", ""),
    "max_torque_nm": ("torque commands beyond +/- this are clamped (and counted)", "N·m"),
}
#: Node-only parameters (not part of the core): name -> (default, description).
NODE_PARAMETERS = {
    "quantities_rate_hz": (100.0, "rate of the per-quantity Float64 topics and bit/stuck [Hz] "
                                  "(at most rate_hz; joint_states always runs at rate_hz)"),
    "clock_rate_hz": (100.0, "rate of /clock [Hz] (at most rate_hz; every /clock costs each sim-time "
                             "node a callback)"),
    "expect_controller": (True, "lockstep: wait for a command after each state (false: run open loop "
                                "as fast as possible)"),
    "step_periods": (1, "number of control periods the ~/step service advances"),
    "start_paused": (False, "start paused (use the ~/resume or ~/step services)"),
    "pause_at_s": (0.0, "pause when the simulated time reaches this [s] (0: never)"),
    "executor": ("events", "rclpy executor of the loop: events (faster) | single_threaded"),
    "realtime_priority": (0, "SCHED_FIFO priority 1-99 for this process (0: normal scheduling; needs "
                             "CAP_SYS_NICE)"),
    "lockstep_give_up_s": (10.0, "lockstep: wall-clock silence of the controller after which the plant stops "
                                 "waiting and applies command_fallback at real-time pace [s] (a shorter silence "
                                 "only delays the step; no publisher on the command topic: at once)"),
    "wait_for_subscribers": (0, "before the first state: wait until every published stream, and the command "
                                "topic a controller publishes, has at least this many subscribers (e.g. 1 for a "
                                "recorder), at most 30 s"),
    "stats_file": ("", "at exit, write the number of messages published per topic to this JSON file "
                       "('': none; drillstring bag verify compares it with a bag)"),
}
EXECUTORS = ("events", "single_threaded")
START_ONLY = ("executor", "realtime_priority", "start_paused", "clock_mode", "wait_for_subscribers", "stats_file")  # clock_mode: sets the QoS
ACK_TIMEOUT_S = 12.0  # at shutdown: wait this long for subscribers to acknowledge what was published [s]
RESEND_AFTER_S = 0.1  # lockstep: re-send the waiting state when its answer is this late, and this often [s]
DRAIN_S = 0.2  # lockstep, plain command after a re-send: answers to the copies are awaited at most this long [s]
SUBSCRIBER_WAIT_S = 30.0  # wait_for_subscribers: longest wait before the first state [s]
STREAM_DEPTH = 10000  # history of the per-period topics (10 s at 1 kHz)


def _help() -> str:
    lines = [
        "usage: plant_node [--ros-args --params-file FILE.yaml -p NAME:=VALUE ...]",
        "",
        "The drill-string plant (node /drillstring/plant): integrates the 2-DOF torsional",
        "stick-slip model once per control period and publishes its state (docs/interfaces.md).",
        "",
        "model parameters (paper Table 1):",
    ]
    defaults = PlantParameters()
    for name in PlantParameters.names():
        lines.append(f"  {name:<20} {getattr(defaults, name):<10g} {MODEL_DESCRIPTIONS[name]} [{MODEL_UNITS[name]}]")
    lines.append("drive and clock settings:")
    settings = PlantSettings()
    for name in PlantSettings.names():
        text, unit = SETTING_DESCRIPTIONS[name]
        value = getattr(settings, name)
        choices = f" ({' | '.join(CHOICES[name])})" if name in CHOICES else ""
        lines.append(f"  {name:<20} {value!s:<10} {text}{choices}{f' [{unit}]' if unit else ''}")
    lines.append("node parameters:")
    for name, (value, text) in NODE_PARAMETERS.items():
        lines.append(f"  {name:<20} {value!s:<10} {text}")
    lines += [
        "",
        f"publishes  {ifc.JOINT_STATES} (sensor_msgs/JointState, joints turntable, bit), the Float64",
        f"           quantities under {ifc.NAMESPACE}/, {ifc.STUCK}, {ifc.CLOCK}, {ifc.DIAGNOSTICS} (1 Hz)",
        f"subscribes {ifc.JOINT_COMMAND} (sensor_msgs/JointState: joint {ifc.COMMAND_JOINT}, effort [N·m] or",
        "           velocity [rad/s], header.stamp = the stamp of the state it answers),",
        f"           {ifc.TORQUE_CMD} [N·m], {ifc.VELOCITY_CMD} [rad/s] (std_msgs/Float64, unstamped)",
        "services   ~/reset ~/pause ~/resume ~/step ~/reset_statistics (std_srvs/Trigger)",
        "",
        "example: plant_node --ros-args --params-file config/fig12.yaml -p clock_mode:=lockstep",
    ]
    return "\n".join(lines)


def validate_node_parameters(values: dict) -> dict:
    """The node-only parameters (:data:`NODE_PARAMETERS`) checked and normalised; ParameterError names the bad one."""
    unknown = sorted(set(values) - set(NODE_PARAMETERS))
    if unknown:
        raise ParameterError(f"unknown plant node parameter {unknown[0]!r}")
    v = {name: values.get(name, default) for name, (default, _) in NODE_PARAMETERS.items()}
    for name in ("quantities_rate_hz", "clock_rate_hz"):
        x = v[name]
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not (math.isfinite(x) and x > 0):
            raise ParameterError(f"parameter {name}={x!r}: expected a number > 0 Hz")
        v[name] = float(x)
    x = v["lockstep_give_up_s"]
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not (math.isfinite(x) and x > 0):
        raise ParameterError(f"parameter lockstep_give_up_s={x!r}: expected a number > 0 s")
    v["lockstep_give_up_s"] = float(x)
    x = v["pause_at_s"]
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not (math.isfinite(x) and x >= 0):
        raise ParameterError(f"parameter pause_at_s={x!r}: expected a number >= 0 s (0: never)")
    v["pause_at_s"] = float(x)
    n = v["wait_for_subscribers"]
    if isinstance(n, bool) or not isinstance(n, int) or n < 0:
        raise ParameterError(f"parameter wait_for_subscribers={n!r}: expected an integer >= 0")
    if not isinstance(v["stats_file"], str):
        raise ParameterError(f"parameter stats_file={v['stats_file']!r}: expected a file path ('' for none)")
    for name in ("expect_controller", "start_paused"):
        if not isinstance(v[name], bool):
            raise ParameterError(f"parameter {name}={v[name]!r}: expected true or false")
    n = v["step_periods"]
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ParameterError(f"parameter step_periods={n!r}: expected an integer >= 1")
    if v["executor"] not in EXECUTORS:
        raise ParameterError(f"parameter executor={v['executor']!r}: expected one of {', '.join(EXECUTORS)}")
    check_priority(v["realtime_priority"])
    return v


def _unit(name: str) -> str:
    if name in MODEL_UNITS:
        return MODEL_UNITS[name]
    return SETTING_DESCRIPTIONS.get(name, ("", ""))[1]


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv if argv is None else argv
    status = check_user_args("plant_node", argv, _help)
    if status is not None:
        return status
    import rclpy
    from rclpy.executors import ExternalShutdownException

    localhost = default_localhost_discovery()
    status = init_ros("plant_node", argv)
    if status is not None:
        return status
    node = None
    code = 0
    try:
        from drillstring_sim.ros.plant_ros import PlantNode

        try:
            node = PlantNode()
        except ParameterError as exc:
            rclpy.logging.get_logger(f"{ifc.NAMESPACE[1:]}.{ifc.PLANT_NODE}").error(str(exc))
            return 2
        if localhost:
            node.get_logger().info("discovery: localhost only (ROS_AUTOMATIC_DISCOVERY_RANGE not set; "
                                   "set it to SUBNET to reach other machines)")
        executor = make_executor(kind=node.executor_name)
        executor.add_node(node)
        set_priority(node.realtime_priority, node.get_logger())
        gc.collect()
        gc.freeze()  # start-up objects leave the collector's generations: shorter pauses in the loop
        node.run(executor, stop_on_signals()[0])
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.get_logger().info(
                f"stopped at t={node.t:.6f} s after {node.steps_total} steps "
                f"(late {node.pacing.late_steps}, re-sent {node.states_resent}, rejected commands {node.rejected}, "
                f"clamped {node.clamped})")
            node.flush(ACK_TIMEOUT_S)
            node.write_stats()
        shutdown(node)
    return code


if __name__ == "__main__":
    sys.exit(main())
