"""The drill-string plant as a ROS 2 node (``/drillstring/plant``).

A thin shell around the core: every :class:`PlantParameters` and
:class:`PlantSettings` field is a ROS parameter, the state is advanced once
per control period by :func:`drillstring_sim.integrator.advance` (the same
function the offline :func:`~drillstring_sim.simulation.simulate` uses), and
each period's state is published on the topics of
:mod:`drillstring_sim.interfaces`.  The contract is ``docs/interfaces.md``.

Clocking (parameter ``clock_mode``):

* ``realtime``: a monotonic deadline loop paces the steps at
  ``rate_hz × real_time_factor`` of the wall clock; incoming commands are
  handled while waiting for the next deadline; late steps are counted.
* ``lockstep``: after publishing state k the plant waits for a command
  received after that publication, then integrates step k+1.  A closed loop
  is deterministic and runs as fast as the round trip allows.

The loop is a plain ``while`` around ``executor.spin_once()``: rclpy timers
are too coarse and jittery at 1 kHz (see ``bench/bench_realtime.py``).

Run ``plant_node --help`` for the parameters.
"""

from __future__ import annotations

import bisect
import gc
import itertools
import math
import sys
import time

from drillstring_sim import interfaces as ifc
from drillstring_sim.errors import ParameterError
from drillstring_sim.integrator import advance, classify
from drillstring_sim.model import outputs
from drillstring_sim.parameters import UNITS as MODEL_UNITS
from drillstring_sim.parameters import PlantParameters
from drillstring_sim.plant_settings import CHOICES, PlantSettings
from drillstring_sim.node_args import check_user_args
from drillstring_sim.node_runtime import (check_priority, default_localhost_discovery, init_ros, make_executor,
                                          set_priority, shutdown, stop_on_signals)

MODEL_DESCRIPTIONS = {
    "J_r": "turntable (top-drive) moment of inertia",
    "J_b": "BHA moment of inertia",
    "k": "equivalent torsional stiffness of the string",
    "c": "equivalent torsional damping of the string",
    "c_r": "drilling-fluid viscous damping at the turntable",
    "c_b": "drilling-fluid viscous damping at the BHA",
    "W_ob": "weight on bit",
    "R_b": "bit radius",
    "mu_sb": "static friction coefficient",
    "mu_cb": "Coulomb (dynamic) friction coefficient",
    "D_v": "zero-velocity band of the Karnopp model",
    "gamma": "Stribeck decay constant",
    "v_f": "Stribeck reference velocity",
}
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
}
EXECUTORS = ("events", "single_threaded")
START_ONLY = ("executor", "realtime_priority", "start_paused", "clock_mode")  # clock_mode: sets the QoS
ACK_TIMEOUT_S = 4.0  # at shutdown: wait this long for subscribers to acknowledge what was published [s]
SYNC_REPUBLISH_S = 0.1  # lockstep handshake: re-publish the waiting state this often [s]
SYNC_GRACE_S = 0.2  # lockstep handshake: drain answers to duplicates this long [s]
RESEND_AFTER_S = 0.1  # lockstep: re-send the waiting state when its answer is this late, and this often [s]
STREAM_DEPTH = 10000  # history of the per-period topics (10 s at 1 kHz)
JITTER_BIN_S = 10e-6
JITTER_BINS = 2000  # 10 µs bins up to 20 ms (beyond: counted in the last bin, the maximum kept exactly)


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
        f"subscribes {ifc.TORQUE_CMD} [N·m], {ifc.VELOCITY_CMD} [rad/s] (std_msgs/Float64)",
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


class _Histogram:
    """Fixed-bin histogram of durations (cheap enough for every step)."""

    def __init__(self) -> None:
        self.counts = [0] * (JITTER_BINS + 1)
        self.n = 0
        self.max = 0.0

    def add(self, value: float) -> None:
        i = int(value / JITTER_BIN_S) if value > 0.0 else 0
        self.counts[i if i < JITTER_BINS else JITTER_BINS] += 1
        self.n += 1
        if value > self.max:
            self.max = value

    def quantile(self, q: float) -> float:
        if not self.n:
            return 0.0
        i = bisect.bisect_left(list(itertools.accumulate(self.counts)), q * self.n)
        return min((i + 1) * JITTER_BIN_S, self.max) if i < JITTER_BINS else self.max


def _finite(x) -> bool:
    return all(map(math.isfinite, x))


def _stamp(msg_stamp, t: float) -> None:
    ns = int(round(t * 1e9))
    msg_stamp.sec, msg_stamp.nanosec = divmod(ns, 1_000_000_000)


def build_node():
    """Create the plant node (imports rclpy lazily so ``--help`` is instant)."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Bool, Float64
    from std_srvs.srv import Trigger

    reliable = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
    # A reliable writer drops its oldest unacknowledged samples once its history is full, so the
    # full-rate streams keep a deep history: a recorder may lag by this many samples and lose none.
    deep = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=STREAM_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)

    class PlantNode(Node):
        def __init__(self) -> None:
            super().__init__(ifc.PLANT_NODE, namespace=ifc.NAMESPACE)
            self._declare()
            self._read_start_parameters()  # raises ParameterError
            self.state = classify(0.0, (0.0, 0.0, 0.0, 0.0), self.params, self.settings.drive_mode,
                                  self.settings.open_loop_command)
            self.k = 0  # steps since the time base
            self.t_base = 0.0
            self.t = 0.0
            self.u = self.settings.open_loop_command
            # commands: latest valid value per kind, wall time of arrival, sequence numbers
            self.cmd = {"torque": None, "velocity": None}
            self.cmd_wall = {"torque": None, "velocity": None}
            self.cmd_seq = 0  # commands (valid or rejected) of the active kind
            self.cmd_pub_index = -1  # publication index current when the last active command arrived
            self.rejected = 0
            self.clamped = 0
            self.fallback_active = False
            self.controller_lost = False
            self.ever_commanded = False
            self.fault: str | None = None
            self.paused = bool(self.get_parameter("start_paused").value)
            self.pending_steps = 0
            self.publications = 0
            self.pub_wall = 0.0
            # statistics
            self.jitter = _Histogram()
            self.window_jitter = _Histogram()
            self.latency = _Histogram()
            self.late_steps = 0
            self.steps_total = 0
            self.resyncs = 0
            self.commands_on_time = 0
            self.commands_stale = 0
            self.rate_window = (time.monotonic(), 0.0)
            self.achieved_rtf = 0.0
            self.waiting_since: float | None = None
            self.sync_needed = True
            self.sync_until: float | None = None
            self.cmd_seq_at_pub = 0
            self._rebase = True
            # lockstep, late answer: the waiting state is re-sent; every copy is answered (controllers answer
            # each joint_states message), so the answers still due to copies of an older state are dropped
            self.answer_late = False
            self.copies = 0  # re-sent copies of the waiting state
            self.discard = 0  # answers still due to copies of states already stepped past
            self.late_answers = 0  # steps whose answer came after command_timeout_s
            self.states_resent = 0
            self.duplicate_answers = 0

            # lockstep: keep-all joint_states, so a subscriber that cannot keep up (a recorder) slows the loop
            # down instead of losing states; the other streams never block the loop (deep keep-last)
            keep_all = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                                  durability=DurabilityPolicy.VOLATILE)
            self.pub_joints = self.create_publisher(
                JointState, ifc.JOINT_STATES, keep_all if self.settings.clock_mode == "lockstep" else deep)
            self.pub_quantities = {name: self.create_publisher(Float64, topic, deep)
                                   for name, topic in ifc.QUANTITY_TOPICS.items()}
            self.pub_stuck = self.create_publisher(Bool, ifc.STUCK, deep)
            self.pub_clock = self.create_publisher(Clock, ifc.CLOCK, deep)
            self.pub_diag = self.create_publisher(DiagnosticArray, ifc.DIAGNOSTICS, reliable)
            # commands: deep history, so a burst of answers (to re-sent copies of a late state) is never cut
            # short on this side, which would upset the lockstep count of answers still due
            commands = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                                  reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
            self.create_subscription(Float64, ifc.TORQUE_CMD, lambda m: self._on_command(m.data, "torque"),
                                     commands)
            self.create_subscription(Float64, ifc.VELOCITY_CMD,
                                     lambda m: self._on_command(m.data, "velocity"), commands)
            self.create_service(Trigger, "~/reset", self._srv_reset)
            self.create_service(Trigger, "~/pause", self._srv_pause)
            self.create_service(Trigger, "~/resume", self._srv_resume)
            self.create_service(Trigger, "~/step", self._srv_step)
            self.create_service(Trigger, "~/reset_statistics", self._srv_reset_statistics)
            self.add_on_set_parameters_callback(self._on_set_parameters)

            self.msg_joints = JointState()
            self.msg_joints.name = list(ifc.JOINT_NAMES)
            self.msg_clock = Clock()
            self.msg_float = Float64()
            self.msg_bool = Bool()
            self._msgs = (DiagnosticArray, DiagnosticStatus, KeyValue)
            self._SetParametersResult = SetParametersResult
            s = self.settings
            self.get_logger().info(
                f"plant ready: {s.clock_mode} at {s.rate_hz:g} Hz, drive_mode {s.drive_mode}, "
                f"open-loop {'torque %g N·m' % s.torque_nm if s.drive_mode == 'torque' else 'velocity %g rad/s' % s.velocity_rad_s}"
                f"{', paused' if self.paused else ''}")

        # -- parameters -----------------------------------------------------
        def _declare(self) -> None:
            defaults = {**PlantParameters().as_dict(),
                        **{n: getattr(PlantSettings(), n) for n in PlantSettings.names()}}
            for name, value in defaults.items():
                text = MODEL_DESCRIPTIONS.get(name) or SETTING_DESCRIPTIONS[name][0]
                unit = _unit(name)
                if name in CHOICES:
                    text += f" ({' | '.join(CHOICES[name])})"
                desc = ParameterDescriptor(description=f"{text}{f' [{unit}]' if unit else ''}",
                                           dynamic_typing=True)
                self.declare_parameter(name, value, desc)
            for name, (value, text) in NODE_PARAMETERS.items():
                self.declare_parameter(name, value, ParameterDescriptor(description=text, dynamic_typing=True))

        def _read_start_parameters(self) -> None:
            overrides = getattr(self, "_parameter_overrides", {})
            known = set(PlantParameters.names()) | set(PlantSettings.names()) | set(NODE_PARAMETERS) | {
                "use_sim_time", "start_type_description_service"}
            unknown = sorted(set(overrides) - known)
            if unknown:
                raise ParameterError(f"unknown parameter {unknown[0]!r} for {ifc.NAMESPACE}/{ifc.PLANT_NODE} "
                                     f"(see plant_node --help)")
            values = {n: self.get_parameter(n).value for n in (*PlantParameters.names(), *PlantSettings.names())}
            self.params = PlantParameters.from_mapping({n: values[n] for n in PlantParameters.names()})
            self.settings = PlantSettings.from_mapping({n: values[n] for n in PlantSettings.names()})
            node_values = {n: self.get_parameter(n).value for n in NODE_PARAMETERS}
            self._apply_node_parameters(node_values, self.settings)

        def _apply_node_parameters(self, values: dict, settings: PlantSettings) -> None:
            v = validate_node_parameters(values)
            self.pause_at_s = v["pause_at_s"]
            self.executor_name = v["executor"]
            self.realtime_priority = v["realtime_priority"]
            self.expect_controller = v["expect_controller"]
            self.step_periods = v["step_periods"]
            self.quantities_rate_hz = v["quantities_rate_hz"]
            self.clock_rate_hz = v["clock_rate_hz"]
            self.lockstep_give_up_s = v["lockstep_give_up_s"]
            self._decimation(settings)

        def _decimation(self, settings: PlantSettings) -> None:
            self.q_every = max(1, int(round(settings.rate_hz / min(self.quantities_rate_hz, settings.rate_hz))))
            self.clock_every = max(1, int(round(settings.rate_hz / min(self.clock_rate_hz, settings.rate_hz))))

        def _on_set_parameters(self, parameters):
            changes = {p.name: p.value for p in parameters}
            try:
                for name in START_ONLY:
                    if name in changes:
                        raise ParameterError(f"parameter {name}: set at start only")
                model = {k: v for k, v in changes.items() if k in PlantParameters.names()}
                sets = {k: v for k, v in changes.items() if k in PlantSettings.names()}
                params = PlantParameters.from_mapping(model, base=self.params) if model else self.params
                settings = PlantSettings.from_mapping(sets, base=self.settings) if sets else self.settings
                node_values = {n: changes.get(n, self.get_parameter(n).value) for n in NODE_PARAMETERS}
                if any(n in changes for n in NODE_PARAMETERS):
                    self._apply_node_parameters(node_values, settings)
            except ParameterError as exc:
                self.get_logger().warning(f"rejected parameter change: {exc}")
                return self._SetParametersResult(successful=False, reason=str(exc))
            if settings.rate_hz != self.settings.rate_hz:
                self.t_base, self.k = self.t, 0
                self._rebase = True
            if settings.drive_mode != self.settings.drive_mode or settings.clock_mode != self.settings.clock_mode:
                self._rebase = True
            self.params, self.settings = params, settings
            self._decimation(settings)
            if changes.keys() - {"use_sim_time"}:
                self.get_logger().info("parameters changed: " + ", ".join(f"{k}={v!r}" for k, v in changes.items()))
            return self._SetParametersResult(successful=True)

        # -- commands ---------------------------------------------------------
        def _on_command(self, value: float, kind: str) -> None:
            now = time.monotonic()
            if self.discard and kind == self.settings.drive_mode:
                # the answer to a re-sent copy of a state the plant already stepped past (same value)
                self.discard -= 1
                self.duplicate_answers += 1
                return
            if kind == self.settings.drive_mode:
                self.cmd_seq += 1
                self.cmd_pub_index = self.publications
                if self.pub_wall:
                    self.latency.add(now - self.pub_wall)
            if not math.isfinite(value):
                self.rejected += 1
                self.get_logger().warning(f"rejected non-finite {kind} command {value!r} "
                                          f"({self.rejected} so far); the last valid command holds",
                                          throttle_duration_sec=1.0)
                return
            if kind == "torque" and abs(value) > self.settings.max_torque_nm:
                self.clamped += 1
                self.get_logger().warning(f"torque command {value:g} N·m clamped to ±max_torque_nm="
                                          f"{self.settings.max_torque_nm:g} ({self.clamped} so far)",
                                          throttle_duration_sec=1.0)
                value = math.copysign(self.settings.max_torque_nm, value)
            self.cmd[kind] = value
            self.cmd_wall[kind] = now
            if kind == self.settings.drive_mode:
                self.ever_commanded = True
                if self.controller_lost:
                    self.controller_lost = False
                    self._rebase = True
                    self.sync_needed = True
                    self.waiting_since = None
                    self.get_logger().info(f"commands on {self._cmd_topic()} are back: resuming")
                elif self.answer_late:
                    self.get_logger().info(
                        f"lockstep: the answer to the state at t={self.t:.6f} s came after "
                        f"{now - self.pub_wall_first:.3f} s; stepping on (no fallback applied)")
                if self.fallback_active:
                    self.fallback_active = False
                    self.get_logger().info("command received: fallback ended")

        def _cmd_topic(self) -> str:
            return ifc.TORQUE_CMD if self.settings.drive_mode == "torque" else ifc.VELOCITY_CMD

        def _input(self, now: float) -> float:
            """The input for the next period: command, open-loop value or fallback."""
            s = self.settings
            kind = s.drive_mode
            value = self.cmd[kind]
            if value is None:
                return s.open_loop_command
            age = now - self.cmd_wall[kind]
            if age > s.command_timeout_s or self.controller_lost:
                if not self.fallback_active:
                    self.fallback_active = True
                    self.get_logger().warning(
                        f"no command on {self._cmd_topic()} for {age:.3f} s (command_timeout_s="
                        f"{s.command_timeout_s:g}): applying command_fallback={s.command_fallback}")
                return 0.0 if s.command_fallback == "zero" else value
            return value

        # -- services ---------------------------------------------------------
        def _srv_reset(self, request, response):
            self.state = classify(0.0, (0.0, 0.0, 0.0, 0.0), self.params, self.settings.drive_mode,
                                  self.settings.open_loop_command)
            self.k, self.t_base, self.t = 0, 0.0, 0.0
            self.u = self.settings.open_loop_command
            self.fault = None
            self.cmd = {"torque": None, "velocity": None}
            self.cmd_wall = {"torque": None, "velocity": None}
            self.fallback_active = self.controller_lost = False
            self.pending_steps = 0
            self._rebase = True
            self.waiting_since = None
            self.sync_needed, self.sync_until = True, None
            self.answer_late, self.copies, self.discard = False, 0, 0
            self.publish_state()
            self.cmd_seq_at_pub = self.cmd_seq
            self.get_logger().info("reset to t=0 s, state at rest")
            response.success, response.message = True, "reset to t=0 s"
            return response

        def _srv_pause(self, request, response):
            self.paused = True
            self.pending_steps = 0
            self.get_logger().info(f"paused at t={self.t:.6f} s")
            response.success, response.message = True, f"paused at t={self.t:.6f} s"
            return response

        def _srv_resume(self, request, response):
            was = self.paused
            self.paused = False
            self._rebase = True
            if was and self.steps_total == 0:
                self.publish_state()  # the initial state again, for subscribers that joined while paused
            self.get_logger().info(f"resumed at t={self.t:.6f} s")
            response.success = True
            response.message = f"resumed at t={self.t:.6f} s" if was else f"was running (t={self.t:.6f} s)"
            return response

        def _srv_reset_statistics(self, request, response):
            self.jitter, self.window_jitter, self.latency = _Histogram(), _Histogram(), _Histogram()
            self.late_steps = self.resyncs = self.commands_on_time = self.commands_stale = 0
            response.success, response.message = True, f"statistics reset at t={self.t:.6f} s"
            return response

        def _srv_step(self, request, response):
            if not self.paused:
                response.success, response.message = False, "not paused: call ~/pause first"
                return response
            self.pending_steps += self.step_periods
            target = self.t + self.pending_steps * self.settings.period_s
            response.success = True
            response.message = f"stepping {self.pending_steps} period(s) to t={target:.6f} s"
            return response

        # -- publishing ---------------------------------------------------------
        def publish_state(self) -> None:
            s = self.settings
            st = self.state
            y = outputs(self.t, st.x, st.stuck, st.direction, self.u, self.params, s.drive_mode)
            m = self.msg_joints
            _stamp(m.header.stamp, self.t)
            m.position = [y.theta_r, y.theta_b]
            m.velocity = [y.omega_r, y.omega_b]
            m.effort = [y.T_m, y.T_fb]
            # joint_states first: the controller's answer is on its way while the rest goes out
            self.pub_wall = self.pub_wall_first = time.monotonic()
            self.publications += 1
            self._publish_joints(m)
            if (self.publications - 1) % self.clock_every == 0:
                _stamp(self.msg_clock.clock, self.t)
                self.pub_clock.publish(self.msg_clock)
            if (self.publications - 1) % self.q_every == 0:
                f = self.msg_float
                for name, pub in self.pub_quantities.items():
                    f.data = float(getattr(y, name))
                    pub.publish(f)
                self.msg_bool.data = bool(y.stuck)
                self.pub_stuck.publish(self.msg_bool)

        def _publish_joints(self, m) -> None:
            """Publish joint_states; a full keep-all history (a subscriber far behind) is waited out, never lost."""
            from rclpy._rclpy_pybind11 import RCLError

            while True:
                try:
                    self.pub_joints.publish(m)
                    return
                except RCLError as exc:
                    if not self.context.ok():
                        raise
                    self.get_logger().warning(
                        f"{ifc.JOINT_STATES}: a subscriber is far behind (keep-all history full: {exc}); "
                        f"waiting for it", throttle_duration_sec=5.0)
                    time.sleep(0.01)

        def resend_state(self) -> None:
            """Re-send the last joint_states message (same stamp, same state); the other streams are not repeated."""
            self.pub_wall = time.monotonic()
            self.copies += 1
            self.states_resent += 1
            self._publish_joints(self.msg_joints)

        def _command_publishers(self) -> int:
            return self.count_publishers(self._cmd_topic())

        def step(self, now: float) -> None:
            s = self.settings
            u = self._input(now)
            if self.ever_commanded and not self.fallback_active:
                if self.cmd_pub_index == self.publications:
                    self.commands_on_time += 1
                else:
                    self.commands_stale += 1
            t_new = self.t_base + (self.k + 1) * s.period_s
            try:
                new, _events = advance(self.state, u, s.period_s, self.params, s.drive_mode, s.max_step_s)
                bad = None if _finite(new.x) else f"theta_r, omega_r, theta_b, omega_b = {new.x}"
            except ArithmeticError as exc:  # overflow inside the step, or an event storm
                bad = f"{type(exc).__name__}: {exc}"
            if bad is not None:
                self.fault = (f"state became non-finite at t={t_new:.6f} s ({bad}); last finite state at "
                              f"t={self.t:.6f} s: theta_r, omega_r, theta_b, omega_b = {self.state.x}, input "
                              f"{u!r}; integration stopped (call ~/reset)")
                self.get_logger().error(self.fault)
                self.publish_diagnostics()
                return
            self.k += 1
            t_old = self.t
            self.state, self.u, self.t = new, u, t_new
            self.steps_total += 1
            self.publish_state()
            if self.pause_at_s and t_old < self.pause_at_s - 1e-9 <= t_new:
                self.paused, self.pending_steps = True, 0
                self.get_logger().info(f"paused at t={t_new:.6f} s (pause_at_s={self.pause_at_s:g})")

        def flush(self, timeout_s: float) -> bool:
            """Wait until reliable subscribers (a recorder behind) acknowledged everything published."""
            from rclpy.duration import Duration

            deadline = time.monotonic() + timeout_s
            pubs = [self.pub_joints, self.pub_stuck, self.pub_clock, self.pub_diag, *self.pub_quantities.values()]
            for pub in pubs:
                left = deadline - time.monotonic()
                if left <= 0 or not pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
                    self.get_logger().warning(f"{pub.topic_name}: not every subscriber acknowledged the last "
                                              f"messages within {timeout_s:g} s")
                    return False
            return True

        def publish_diagnostics(self) -> None:
            DiagnosticArray, DiagnosticStatus, KeyValue = self._msgs
            now = time.monotonic()
            w0, t0 = self.rate_window
            if now > w0:
                self.achieved_rtf = (self.t - t0) / (now - w0) if self.t >= t0 else 0.0
            self.rate_window = (now, self.t)
            s = self.settings
            age = None
            if self.cmd_wall[s.drive_mode] is not None:
                age = now - self.cmd_wall[s.drive_mode]
            j, wj = self.jitter, self.window_jitter
            values = {
                "sim_time_s": f"{self.t:.6f}",
                "clock_mode": s.clock_mode,
                "rate_hz": f"{s.rate_hz:g}",
                "paused": str(self.paused).lower(),
                "steps": str(self.steps_total),
                "late_steps": str(self.late_steps),
                "late_step_fraction": f"{self.late_steps / j.n:.6f}" if j.n else "0",
                "resyncs": str(self.resyncs),
                "step_jitter_p50_ms": f"{j.quantile(0.5) * 1e3:.3f}",
                "step_jitter_p99_ms": f"{j.quantile(0.99) * 1e3:.3f}",
                "step_jitter_max_ms": f"{j.max * 1e3:.3f}",
                "step_jitter_window_p99_ms": f"{wj.quantile(0.99) * 1e3:.3f}",
                "step_jitter_window_max_ms": f"{wj.max * 1e3:.3f}",
                "achieved_real_time_factor": f"{self.achieved_rtf:.3f}",
                "command_age_s": "never" if age is None else f"{age:.3f}",
                "command_round_trip_p50_ms": f"{self.latency.quantile(0.5) * 1e3:.3f}",
                "command_round_trip_p99_ms": f"{self.latency.quantile(0.99) * 1e3:.3f}",
                "commands_on_time": str(self.commands_on_time),
                "commands_stale": str(self.commands_stale),
                "rejected_commands": str(self.rejected),
                "clamped_commands": str(self.clamped),
                "fallback_active": str(self.fallback_active).lower(),
                "controller_lost": str(self.controller_lost or self.answer_late).lower(),
                "lockstep_waiting_s": (f"{now - self.waiting_since:.3f}" if self.waiting_since is not None
                                       else "0"),
                "late_answers": str(self.late_answers),
                "states_resent": str(self.states_resent),
                "duplicate_answers": str(self.duplicate_answers),
                "theta_r_rad": repr(self.state.x[0]),
                "omega_r_rad_s": repr(self.state.x[1]),
                "theta_b_rad": repr(self.state.x[2]),
                "omega_b_rad_s": repr(self.state.x[3]),
            }
            self.window_jitter = _Histogram()
            status = DiagnosticStatus()
            status.name = f"{ifc.NAMESPACE}/{ifc.PLANT_NODE}"
            status.hardware_id = "drillstring"
            if self.fault:
                status.level, status.message = DiagnosticStatus.ERROR, self.fault
            elif self.controller_lost or self.fallback_active:
                status.level = DiagnosticStatus.WARN
                status.message = f"no controller: command_fallback={s.command_fallback} applied"
            elif self.answer_late:
                status.level = DiagnosticStatus.WARN
                status.message = (f"lockstep: controller lost? no command on {self._cmd_topic()} for "
                                  f"{now - self.waiting_since:.1f} s after the state at t={self.t:.6f} s; "
                                  f"waiting (command_fallback after lockstep_give_up_s="
                                  f"{self.lockstep_give_up_s:g} s)")
            elif self.waiting_since is not None and now - self.waiting_since > s.command_timeout_s:
                status.level = DiagnosticStatus.WARN
                status.message = f"lockstep: waiting for a command on {self._cmd_topic()}"
            elif self.rejected or self.clamped:
                status.level = DiagnosticStatus.WARN
                status.message = f"{self.rejected} command(s) rejected, {self.clamped} clamped"
            elif s.clock_mode == "realtime" and j.n and self.late_steps / j.n > 1e-3:
                status.level = DiagnosticStatus.WARN
                status.message = f"{self.late_steps} late steps ({self.late_steps / j.n:.3%})"
            else:
                status.level = DiagnosticStatus.OK
                status.message = "paused" if self.paused else "running"
            status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
            arr = DiagnosticArray()
            _stamp(arr.header.stamp, self.t)
            arr.status = [status]
            self.pub_diag.publish(arr)

        # -- main loop ------------------------------------------------------------
        def run(self, executor, stop=None) -> None:
            spin = executor.spin_once
            monotonic = time.monotonic
            self._rebase = True
            self.waiting_since = None
            self.publish_state()
            self.cmd_seq_at_pub = self.cmd_seq
            next_diag = monotonic() + 1.0
            sched_t0 = sched_k = 0
            warned_at = None
            stopped = stop.is_set if stop is not None else (lambda: False)
            while self.context.ok() and not stopped():
                now = monotonic()
                idle = self.fault is not None or (self.paused and self.pending_steps == 0)
                if now >= next_diag and (idle or not (self.settings.clock_mode == "realtime" or self.controller_lost)):
                    # paced mode: diagnostics go out right after a step (the most slack before a deadline)
                    self.publish_diagnostics()
                    next_diag = now + 1.0
                if idle:
                    spin(timeout_sec=min(0.05, max(0.0, next_diag - now)))
                    self._rebase = True
                    self.waiting_since = None
                    continue
                s = self.settings
                period = s.period_s
                paced = s.clock_mode == "realtime" or self.controller_lost
                if s.clock_mode == "lockstep" and self.expect_controller and not self.controller_lost:
                    if self.waiting_since is None:
                        self.waiting_since = now
                    waited = now - self.waiting_since
                    if self.sync_needed:
                        # handshake (start, reset, controller back): re-publish the current state until a
                        # controller answers, then let answers to the duplicates drain before stepping
                        if self.cmd_seq == self.cmd_seq_at_pub:
                            if now - self.pub_wall > SYNC_REPUBLISH_S:
                                self.publish_state()
                                self.cmd_seq_at_pub = self.cmd_seq
                            if waited > s.command_timeout_s and (
                                    warned_at is None or now - warned_at > max(5.0, s.command_timeout_s)):
                                warned_at = now
                                self.get_logger().warning(
                                    f"lockstep: waiting for a controller on {self._cmd_topic()} "
                                    f"({waited:.1f} s so far; set expect_controller:=false to run open loop)")
                            spin(timeout_sec=0.02)
                            continue
                        if self.sync_until is None:
                            self.sync_until = now + SYNC_GRACE_S
                        if now < self.sync_until:
                            spin(timeout_sec=self.sync_until - now)
                            continue
                        self.sync_needed = False
                        self.sync_until = None
                        self.get_logger().info(f"lockstep: controller answered after {waited:.2f} s; "
                                               f"stepping from t={self.t:.6f} s")
                    elif self.cmd_seq == self.cmd_seq_at_pub or self.discard:
                        # wait for the answer to the state just published (answers still due to re-sent
                        # copies of the previous state come first and are dropped)
                        if waited > RESEND_AFTER_S and now - self.pub_wall > RESEND_AFTER_S:
                            # no answer yet: re-send the state (a new sample also makes the middleware repair
                            # a lost one at once instead of at its next heartbeat); the step keeps waiting
                            gone = waited > s.command_timeout_s and self._command_publishers() == 0
                            if not gone:
                                self.resend_state()
                        else:
                            gone = False
                        if waited > s.command_timeout_s and not self.answer_late:
                            self.answer_late = True
                            self.late_answers += 1
                            self.get_logger().warning(
                                f"lockstep: no command on {self._cmd_topic()} for {waited:.3f} s after the "
                                f"state at t={self.t:.6f} s: controller lost? still waiting, re-sending the "
                                f"state (command_fallback={s.command_fallback} after lockstep_give_up_s="
                                f"{self.lockstep_give_up_s:g} s or when no publisher is left)")
                        if gone or waited > self.lockstep_give_up_s:
                            self.controller_lost = True
                            self.answer_late = False
                            self.copies = self.discard = 0
                            self._rebase = True
                            self.get_logger().warning(
                                f"lockstep: no command on {self._cmd_topic()} for {waited:.3f} s after the "
                                f"state at t={self.t:.6f} s{' and no publisher on it' if gone else ''}: "
                                f"controller lost, applying command_fallback={s.command_fallback} at "
                                f"real-time pace until commands return")
                            continue
                        spin(timeout_sec=0.02)
                        continue
                    # answered: the answers to the re-sent copies of this state are still to come
                    self.discard += max(0, self.copies - (self.cmd_seq - self.cmd_seq_at_pub - 1))
                    self.copies = 0
                    self.answer_late = False
                    self.waiting_since = None
                    warned_at = None
                elif paced:
                    if self._rebase:
                        sched_t0, sched_k = now, self.steps_total
                        self._rebase = False
                    deadline = sched_t0 + (self.steps_total + 1 - sched_k) * period / s.real_time_factor
                    rem = deadline - now
                    if rem > 0.0:
                        spin(timeout_sec=min(rem, 0.1))
                        continue
                    late = -rem
                    self.jitter.add(late)
                    self.window_jitter.add(late)
                    if late > period / s.real_time_factor:
                        self.late_steps += 1
                        if late > 0.1 + 10 * period / s.real_time_factor:
                            # far behind: give up on catching up, restart the schedule
                            self.resyncs += 1
                            self._rebase = True
                else:
                    # lockstep open loop: as fast as possible, but keep serving callbacks
                    spin(timeout_sec=0.0)
                if self.pending_steps:
                    self.pending_steps -= 1
                self.step(monotonic())
                if paced:
                    now = monotonic()
                    if now >= next_diag:
                        self.publish_diagnostics()
                        next_diag = now + 1.0
                # in lockstep, a command that arrived before this publication answers an older state
                self.cmd_seq_at_pub = self.cmd_seq

    return PlantNode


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
        PlantNode = build_node()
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
                f"(late {node.late_steps}, rejected commands {node.rejected}, clamped {node.clamped})")
            node.flush(ACK_TIMEOUT_S)
        shutdown(node)
    return code


if __name__ == "__main__":
    sys.exit(main())
