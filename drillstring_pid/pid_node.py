"""The paper's PID as a ROS 2 node (``/drillstring/pid``).

Subscribes ``/drillstring/joint_states`` and publishes one
``/drillstring/turntable/torque_cmd`` per state received, computed by the
core :class:`~drillstring_pid.pid.PID` with the state's header stamp as the
controller's time (so the loop is exact in lockstep and in realtime alike).
Every :class:`~drillstring_pid.pid.PIDGains` field is a ROS parameter,
changeable at run time (validated; a bad value is rejected with the reason
and the running value stays).  ``use_sim_time`` defaults to true.

Stale input: when no state arrives for ``state_timeout_s`` of wall-clock
time (plant died or paused) the integrator is frozen (the gap is not
integrated, so no wind-up) and the loop resumes bumplessly with the next
state; a stamp that goes backwards (plant reset) resets the controller.
"""

from __future__ import annotations

import math
import sys
import time

from drillstring_pid.pid import ANTI_WINDUP_MODES, PID, PIDGains
from drillstring_sim import interfaces as ifc
from drillstring_sim.errors import ParameterError
from drillstring_sim.node_args import check_user_args

DESCRIPTIONS = {
    "K_p": "proportional gain on the bit-speed error Omega - omega_b [N·m·s/rad]",
    "K_i": "integral gain on the turntable-speed error Omega - omega_r [N·m/rad]",
    "K_d": "gain on the twist rate omega_r - omega_b [N·m·s/rad]",
    "setpoint_rad_s": "desired bit speed Omega [rad/s]",
    "u_min_nm": "lower output limit [N·m] (-inf: none)",
    "u_max_nm": "upper output limit [N·m] (inf: none)",
    "anti_windup": f"anti-windup ({' | '.join(ANTI_WINDUP_MODES)})",
    "tracking_time_s": "back-calculation tracking time [s]",
    "derivative_filter_s": "time constant of the low-pass on the derivative term [s] (0: none)",
}
NODE_PARAMETERS = {
    "state_timeout_s": (0.5, "wall-clock silence on joint_states after which the integrator is frozen [s]"),
    "realtime_priority": (0, "SCHED_FIFO priority 1-99 for this process (0: normal scheduling)"),
}


def _help() -> str:
    g = PIDGains()
    lines = ["usage: pid_node [--ros-args --params-file FILE.yaml -p NAME:=VALUE ...]", "",
             "The paper's PID (eq. 21) as node /drillstring/pid: one torque command per joint state,",
             "  U = K_p (Omega - omega_b) + K_i int(Omega - omega_r) dt + K_d (omega_r - omega_b)",
             "", "parameters (changeable at run time):"]
    for name in PIDGains.names():
        lines.append(f"  {name:<20} {getattr(g, name)!s:<8} {DESCRIPTIONS[name]}")
    for name, (value, text) in NODE_PARAMETERS.items():
        lines.append(f"  {name:<20} {value!s:<8} {text}")
    lines += ["  use_sim_time         true     (default true here)", "",
              f"subscribes {ifc.JOINT_STATES} (sensor_msgs/JointState)",
              f"publishes  {ifc.TORQUE_CMD} (std_msgs/Float64, N·m)", "",
              "example: pid_node --ros-args --params-file config/fig12.yaml -p K_i:=20.0"]
    return "\n".join(lines)


def _gain_value(v):
    # YAML/CLI may give "inf"/".inf" strings for the limits; ROS gives floats for .inf already
    if isinstance(v, str) and v.strip().lower() in ("inf", "+inf", ".inf", "-inf", "-.inf"):
        return float(v.replace(".", ""))
    return v


def build_node():
    from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    reliable = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE)
    deep = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10000, reliability=ReliabilityPolicy.RELIABLE)

    class PIDNode(Node):
        def __init__(self) -> None:
            super().__init__(ifc.PID_NODE, namespace=ifc.NAMESPACE)
            overrides = getattr(self, "_parameter_overrides", {})
            if "use_sim_time" not in overrides:
                self.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, True)])
            known = set(PIDGains.names()) | set(NODE_PARAMETERS) | {"use_sim_time", "start_type_description_service"}
            unknown = sorted(set(overrides) - known)
            if unknown:
                raise ParameterError(f"unknown parameter {unknown[0]!r} for {ifc.NAMESPACE}/{ifc.PID_NODE} "
                                     f"(see pid_node --help)")
            defaults = PIDGains()
            for name in PIDGains.names():
                self.declare_parameter(name, getattr(defaults, name),
                                       ParameterDescriptor(description=DESCRIPTIONS[name], dynamic_typing=True))
            for name, (value, text) in NODE_PARAMETERS.items():
                self.declare_parameter(name, value, ParameterDescriptor(description=text, dynamic_typing=True))
            gains = PIDGains.from_mapping({n: _gain_value(self.get_parameter(n).value) for n in PIDGains.names()})
            self.state_timeout_s = self._check_timeout(self.get_parameter("state_timeout_s").value)
            from drillstring_sim.plant_node import check_priority

            self.realtime_priority = check_priority(self.get_parameter("realtime_priority").value)
            self.pid = PID(gains)
            self._SetParametersResult = SetParametersResult
            self.add_on_set_parameters_callback(self._on_set_parameters)
            # deep keep-last: never blocks the answer (a keep-all writer would stall the loop behind a slow
            # recorder), yet a recorder may lag 10000 commands and lose none
            self.pub = self.create_publisher(Float64, ifc.TORQUE_CMD, deep)
            self.create_subscription(JointState, ifc.JOINT_STATES, self._on_state, reliable)
            self.msg = Float64()
            self.index: tuple[int, int] | None = None
            self.t_last: float | None = None
            self.wall_last: float | None = None
            self.frozen = False
            self.dt_last = math.inf
            self.answered = False  # self.msg holds the answer to the state at t_last
            self.bad_states = 0
            self.create_timer(0.1, self._watch, clock=self._wall_clock())
            self.get_logger().info(
                f"PID ready: K_p={gains.K_p:g} K_i={gains.K_i:g} K_d={gains.K_d:g} "
                f"setpoint {gains.setpoint_rad_s:g} rad/s")

        @staticmethod
        def _check_timeout(v) -> float:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
                raise ParameterError(f"parameter state_timeout_s={v!r}: expected a number > 0 s")
            return float(v)

        def _wall_clock(self):
            from rclpy.clock import Clock, ClockType

            return Clock(clock_type=ClockType.STEADY_TIME)

        def _on_set_parameters(self, parameters):
            changes = {p.name: _gain_value(p.value) for p in parameters if p.name in PIDGains.names()}
            try:
                for p in parameters:
                    if p.name == "state_timeout_s":
                        self._check_timeout(p.value)
                    if p.name == "realtime_priority":
                        raise ParameterError("parameter realtime_priority: set at start only")
                gains = PIDGains.from_mapping(changes, base=self.pid.gains) if changes else self.pid.gains
            except ParameterError as exc:
                self.get_logger().warning(f"rejected parameter change: {exc}")
                return self._SetParametersResult(successful=False, reason=str(exc))
            for p in parameters:
                if p.name == "state_timeout_s":
                    self.state_timeout_s = float(p.value)
            if changes:
                self.pid.set_gains(gains)
                self.get_logger().info("gains changed: " + ", ".join(f"{k}={v!r}" for k, v in changes.items()))
            return self._SetParametersResult(successful=True)

        def _watch(self) -> None:
            # only once the plant ran (a second, later state arrived): before, a plant that published its
            # initial state and waits to be resumed is not silent
            if (not self.frozen and self.wall_last is not None and self.dt_last != math.inf
                    and time.monotonic() - self.wall_last > self.state_timeout_s):
                self.frozen = True
                self.get_logger().warning(
                    f"no joint_states for {time.monotonic() - self.wall_last:.2f} s: integrator frozen at "
                    f"{self.pid.integral_nm:g} N·m (last state t={self.t_last:.6f} s)")

        def _on_state(self, msg) -> None:
            if self.index is None or len(msg.name) != 2 or tuple(msg.name) != self._names:
                try:
                    self._names = tuple(msg.name)
                    self.index = (self._names.index(ifc.JOINT_NAMES[0]), self._names.index(ifc.JOINT_NAMES[1]))
                except ValueError:
                    self.index = None
                    self.bad_states += 1
                    self.get_logger().warning(f"joint_states without joints {ifc.JOINT_NAMES}: {msg.name}",
                                              throttle_duration_sec=5.0)
                    return
            ir, ib = self.index
            try:
                w_r, w_b = msg.velocity[ir], msg.velocity[ib]
            except IndexError:
                self.bad_states += 1
                return
            t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            if not (math.isfinite(w_r) and math.isfinite(w_b)):
                self.bad_states += 1
                self.get_logger().warning(f"non-finite state at t={t:.6f} s ignored", throttle_duration_sec=5.0)
                return
            if self.t_last is not None and t < self.t_last:
                self.get_logger().info(f"state time went back from {self.t_last:.6f} s to {t:.6f} s "
                                       f"(plant reset): controller reset")
                self.pid.reset()
            elif self.frozen:
                gap = t - self.t_last
                if gap > 2.0 * self.dt_last:
                    # the plant went on (or restarted) without us: do not integrate the silent gap
                    self.pid.skip_gap()
                self.get_logger().info(f"joint_states back at t={t:.6f} s after a {gap:.6f} s gap: "
                                       f"integrator resumes from {self.pid.integral_nm:g} N·m")
            self.frozen = False
            repeated = t == self.t_last and self.answered
            if self.t_last is not None and t > self.t_last:
                self.dt_last = t - self.t_last
            self.t_last = t
            self.wall_last = time.monotonic()
            if repeated:
                # the plant re-sent a state (lockstep, late answer): the same answer again, nothing integrated
                self.pub.publish(self.msg)
                return
            self.msg.data = self.pid.update(t, w_r, w_b)
            self.answered = True
            self.pub.publish(self.msg)

    PIDNode._names = ()
    return PIDNode


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv if argv is None else argv
    status = check_user_args("pid_node", argv, _help)
    if status is not None:
        return status
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from rclpy.signals import SignalHandlerOptions

    from drillstring_sim.plant_node import default_localhost_discovery

    default_localhost_discovery()
    try:
        # own SIGINT handling: the context stays valid for the last log line
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # noqa: BLE001 - rcl argument/params-file errors: one line
        print(f"pid_node: error: {str(exc).splitlines()[0] if str(exc) else exc!r}", file=sys.stderr)
        return 2
    node = None
    try:
        PIDNode = build_node()
        try:
            node = PIDNode()
        except ParameterError as exc:
            rclpy.logging.get_logger(f"{ifc.NAMESPACE[1:]}.{ifc.PID_NODE}").error(str(exc))
            return 2
        from drillstring_sim.plant_node import _stop_on_signals, make_executor, set_priority

        executor = make_executor()
        executor.add_node(node)
        set_priority(node.realtime_priority, node.get_logger())
        stop = _stop_on_signals()
        while rclpy.ok() and not stop.is_set():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            from rclpy.duration import Duration

            node.pub.wait_for_all_acked(Duration(seconds=4))  # a recorder behind gets the last commands
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
