"""Any core controller of :mod:`drillstring_pid.controllers` as a ROS 2 node.

One node class for every controller, the paper's PID included, with one topic
contract (``docs/interfaces.md``): subscribe ``/drillstring/joint_states``,
publish one stamped command on ``/drillstring/joint_command`` per state received
(``sensor_msgs/JointState``, joint ``turntable``, effort = the motor torque,
``header.stamp`` = the state's stamp), computed with the state's stamp as the
controller's time, so the loop is exact in lockstep and in realtime alike.
Inputs: ω_r, ω_b (velocities) and T_m (the turntable effort, the torque in
force).  Every gains field is a ROS
parameter, changeable at run time (validated: a bad value is rejected with
the reason and the running value stays).  ``use_sim_time`` defaults to true.

Executables (``setup.py``): ``pid_node`` (node ``/drillstring/pid``, module
:mod:`drillstring_pid.ros.pid_node`), ``softspeed_node`` (``/drillstring/softspeed``),
``ztorque_node`` (``/drillstring/ztorque``), ``stiff_pi_node``
(``/drillstring/stiff_pi``), or ``controller_node NAME``.  The node name is
the case-file section, so ``--params-file config/CASE.yaml`` configures it.

Stale input: when no state arrives for ``state_timeout_s`` of wall-clock
time (plant died; a plant that announced a pause or the end of its run on
``/diagnostics`` is not silent) the integrator is frozen (the gap is not
integrated, so no wind-up) and the loop resumes bumplessly with the next
state; a stamp that goes backwards (plant ``~/reset``) resets the
controller.  A repeated state (same stamp: the lockstep plant re-sending)
gets the same answer again, nothing integrated.
"""

from __future__ import annotations

import math
import sys
from dataclasses import fields

from drillstring_pid.controllers import CONTROLLERS
from drillstring_sim import interfaces as ifc
from drillstring_sim.core.errors import ParameterError
from drillstring_sim.ros.node_args import check_user_args

DESCRIPTIONS = {
    "setpoint_rad_s": "desired rotary speed Omega [rad/s]",
    "K_p": "proportional gain on Omega_ref - omega_r [N·m·s/rad]",
    "K_i": "integral gain on Omega_ref - omega_r [N·m/rad]",
    "u_min_nm": "lower output limit [N·m] (-inf: none)",
    "u_max_nm": "upper output limit [N·m] (inf: none)",
    "anti_windup": "anti-windup (none | back_calculation | conditional)",
    "tracking_time_s": "back-calculation tracking time [s]",
    "impedance_nm_s_rad": "string impedance zeta the torque correction goes through [N·m·s/rad]",
    "J_r_kgm2": "top-drive inertia in the string-torque estimate T_m - J_r domega_r/dt [kg·m²]",
    "band_low_hz": "high-pass corner of the string-torque band-pass [Hz]",
    "band_high_hz": "low-pass corner of the string-torque band-pass [Hz]",
    "correction_limit_rad_s": "largest speed correction |Omega_ref - Omega| [rad/s]",
}
SUMMARY = {
    "pid": "The paper's PID (eq. 21): U = K_p (Omega - omega_b) + K_i int(Omega - omega_r) dt "
           "+ K_d (omega_r - omega_b)",
    "softspeed": "SoftSpeed-style PI speed controller, impedance-matched: K_p = sqrt(k J_b), K_i = J_r k/J_b",
    "ztorque": "Z-Torque-style: stiff PI on Omega - BP(T_m - J_r domega_r/dt)/zeta",
    "stiff-pi": "stiff PI speed controller (industry baseline), bandwidth 1 Hz on Table 1",
}
#: the PID's gains mean other things than the speed PI's of the same name
PID_DESCRIPTIONS = {
    "K_p": "proportional gain on the bit-speed error Omega - omega_b [N·m·s/rad]",
    "K_i": "integral gain on the turntable-speed error Omega - omega_r [N·m/rad]",
    "K_d": "gain on the twist rate omega_r - omega_b [N·m·s/rad]",
    "setpoint_rad_s": "desired bit speed Omega [rad/s]",
    "u_min_nm": DESCRIPTIONS["u_min_nm"],
    "u_max_nm": DESCRIPTIONS["u_max_nm"],
    "anti_windup": DESCRIPTIONS["anti_windup"],
    "tracking_time_s": DESCRIPTIONS["tracking_time_s"],
    "derivative_filter_s": "time constant of the low-pass on the derivative term [s] (0: none)",
}
#: what the "ready" log line shows
SHOWN = ("setpoint_rad_s", "K_p", "K_i", "K_d", "impedance_nm_s_rad")
NODE_PARAMETERS = {
    "state_timeout_s": (0.5, "wall-clock silence on joint_states after which the integrator is frozen [s]"),
    "state_queue_depth": (10, "joint_states subscription depth (keep last; at start only): raise it to "
                              "answer every state of a bunched replay"),
    "realtime_priority": (0, "SCHED_FIFO priority 1-99 for this process (0: normal scheduling; at start only)"),
    "stats_file": ("", "at exit, write the number of commands published to this JSON file ('': none; at start "
                       "only)"),
}
START_ONLY = ("state_queue_depth", "realtime_priority", "stats_file")


def check_node_parameters(values: dict) -> dict:
    """Validated node parameters (not gains) of a controller node; ParameterError names the bad one."""
    from drillstring_sim.ros.node_runtime import check_priority

    out = {}
    for name, v in values.items():
        if name == "state_timeout_s":
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
                raise ParameterError(f"parameter state_timeout_s={v!r}: expected a number > 0 s")
            v = float(v)
        elif name == "state_queue_depth":
            if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= 100_000:
                raise ParameterError(f"parameter state_queue_depth={v!r}: expected an integer 1-100000")
        elif name == "realtime_priority":
            v = check_priority(v)
        elif name == "stats_file" and not isinstance(v, str):
            raise ParameterError(f"parameter stats_file={v!r}: expected a file path ('' for none)")
        out[name] = v
    return out


def descriptions(kind: str) -> dict[str, str]:
    return PID_DESCRIPTIONS if kind == "pid" else DESCRIPTIONS


def executable(kind: str) -> str:
    return node_name(kind) + "_node"


def node_name(kind: str) -> str:
    return CONTROLLERS[kind][2]


def _help(kind: str) -> str:
    gains_type = CONTROLLERS[kind][1]
    g = gains_type()
    exe = executable(kind)
    texts = descriptions(kind)
    lines = [f"usage: {exe} [--ros-args --params-file FILE.yaml -p NAME:=VALUE ...]", "",
             f"{SUMMARY[kind]}", f"as node {ifc.NAMESPACE}/{node_name(kind)}: one torque command per joint state.",
             f"Equations and tuning: docs/{'model' if kind == 'pid' else 'controllers'}.md.", "", "parameters (changeable at run time):"]
    for f in fields(gains_type):
        value = getattr(g, f.name)
        text = f"{value:.6g}" if isinstance(value, float) else str(value)
        lines.append(f"  {f.name:<24} {text:<10} {texts[f.name]}")
    for name, (value, text) in NODE_PARAMETERS.items():
        lines.append(f"  {name:<24} {value!s:<10} {text}")
    lines += ["  use_sim_time             true       (default true here)", "",
              f"subscribes {ifc.JOINT_STATES} (sensor_msgs/JointState: velocity omega_r, omega_b"
              + ("" if kind == "pid" else "; turntable effort T_m") + ")",
              f"publishes  {ifc.JOINT_COMMAND} (sensor_msgs/JointState: joint {ifc.COMMAND_JOINT}, effort N·m, "
              "header.stamp = the state's)", "",
              f"example: {exe} --ros-args --params-file config/fig12.yaml -p setpoint_rad_s:=5.0"
              + (" -p state_queue_depth:=1000" if kind == "pid" else "")]
    return "\n".join(lines)


def _value(v):
    # "inf"/"-inf" strings (CLI or YAML) for the output limits; ints become floats in the gains
    if isinstance(v, str) and v.strip().lower() in ("inf", "+inf", ".inf", "-inf", "-.inf"):
        return float(v.replace(".", ""))
    return v


def run(kind: str, argv: list[str]) -> int:
    """Run the node of controller ``kind`` until SIGINT/SIGTERM; exit status 0, or 2 for bad input."""
    exe = executable(kind)
    status = check_user_args(exe, argv, lambda: _help(kind))
    if status is not None:
        return status
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from drillstring_sim.ros.node_runtime import (default_localhost_discovery, init_ros, make_executor, set_priority,
                                              shutdown, stop_on_signals)

    default_localhost_discovery()
    status = init_ros(exe, argv)
    if status is not None:
        return status
    node = None
    try:
        from drillstring_pid.ros.controller_ros import ControllerNode

        try:
            node = ControllerNode(kind)
        except ParameterError as exc:
            print(f"{exe}: error: {exc}", file=sys.stderr)
            return 2
        executor = make_executor()
        executor.add_node(node)
        set_priority(node.realtime_priority, node.get_logger())
        stop, _ = stop_on_signals()
        while rclpy.ok() and not stop.is_set():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            from rclpy.duration import Duration

            if not node.pub.wait_for_all_acked(Duration(seconds=4)):  # a recorder behind gets the last commands
                node.get_logger().warning(f"{ifc.JOINT_COMMAND}: not acknowledged within 4 s by every one of its "
                                          f"{node.pub.get_subscription_count()} subscriber(s): some of the last "
                                          f"commands may be missing there")
            node.write_stats()
        shutdown(node)
    return 0


def softspeed_main(argv=None) -> int:
    return run("softspeed", sys.argv if argv is None else argv)


def ztorque_main(argv=None) -> int:
    return run("ztorque", sys.argv if argv is None else argv)


def stiff_pi_main(argv=None) -> int:
    return run("stiff-pi", sys.argv if argv is None else argv)


def main(argv=None) -> int:
    """``controller_node NAME [--ros-args ...]``: the node of any controller (pid: as pid_node)."""
    argv = sys.argv if argv is None else argv
    choices = list(CONTROLLERS)
    if len(argv) < 2 or argv[1] in ("-h", "--help"):
        print(f"usage: controller_node {{{','.join(choices)}}} [--ros-args ...]   (NAME --help: its parameters)")
        return 0 if len(argv) >= 2 else 2
    if argv[1] not in choices:
        print(f"controller_node: error: unknown controller {argv[1]!r} (one of: {', '.join(choices)})",
              file=sys.stderr)
        return 2
    return run(argv[1], [argv[0], *argv[2:]])


if __name__ == "__main__":
    sys.exit(main())
