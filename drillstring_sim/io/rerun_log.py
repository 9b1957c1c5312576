"""The plant's quantities as Rerun entities, and the default blueprint.

Shared by the live bridge (:mod:`drillstring_sim.ros.rerun_bridge`), the bag
conversion (:mod:`drillstring_sim.io.rerun_convert`) and offline runs
(:func:`log_simulation`), so every ``.rrd`` of the project has the same
entity paths, series names (with SI units) and layout.

Everything is logged on one timeline, ``sim_time`` (a duration timeline,
nanoseconds of simulation time: the ``header.stamp`` of ``joint_states`` or
the ``t`` column of a simulation).  Rows are sent in batches with
:func:`rerun.send_columns`, never one ``log`` call per scalar.

Entities (one scalar series each unless noted)::

    velocities/omega_r   ω_r turntable velocity [rad/s]
    velocities/omega_b   ω_b bit velocity [rad/s]
    velocities/velocity_cmd   turntable velocity command [rad/s] (live/bag only)
    torques/T_m          motor torque [N·m]
    torques/T_eb         drive torque at the bit [N·m]
    torques/T_fb         bit friction torque [N·m]
    torques/torque_cmd   turntable torque command [N·m] (live/bag only)
    angles/theta_r, angles/theta_b   [rad]
    acceleration/alpha_b bit acceleration [rad/s²]
    relative/theta_br, relative/omega_br   θ_b − θ_r [rad], ω_b − ω_r [rad/s]
    phase/stuck          1 = stick phase, 0 = slip (step plot)
    phase_plane/trajectory   LineStrips2D: one segment per row from the
                         previous (θ_br, ω_br) point to this one, x = θ_br [rad],
                         y = ω_br [rad/s] (Rerun's 2D views draw y downwards)

No ROS import here: this module is plain numpy + rerun-sdk.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

APPLICATION_ID = "drillstring"
TIMELINE = "sim_time"

#: quantity → (entity path, series name with unit, RGB colour)
SERIES: dict[str, tuple[str, str, tuple[int, int, int]]] = {
    "omega_r": ("velocities/omega_r", "ω_r turntable [rad/s]", (31, 119, 180)),
    "omega_b": ("velocities/omega_b", "ω_b bit [rad/s]", (255, 127, 14)),
    "velocity_cmd": ("velocities/velocity_cmd", "velocity command [rad/s]", (127, 127, 127)),
    "T_m": ("torques/T_m", "T_m motor [N·m]", (31, 119, 180)),
    "T_eb": ("torques/T_eb", "T_eb drive at bit [N·m]", (44, 160, 44)),
    "T_fb": ("torques/T_fb", "T_fb bit friction [N·m]", (214, 39, 40)),
    "torque_cmd": ("torques/torque_cmd", "torque command [N·m]", (127, 127, 127)),
    "theta_r": ("angles/theta_r", "θ_r turntable [rad]", (31, 119, 180)),
    "theta_b": ("angles/theta_b", "θ_b bit [rad]", (255, 127, 14)),
    "alpha_b": ("acceleration/alpha_b", "α_b bit acceleration [rad/s²]", (148, 103, 189)),
    "theta_br": ("relative/theta_br", "θ_br = θ_b − θ_r [rad]", (140, 86, 75)),
    "omega_br": ("relative/omega_br", "ω_br = ω_b − ω_r [rad/s]", (227, 119, 194)),
    "stuck": ("phase/stuck", "stick phase [1 = stuck, 0 = slip]", (214, 39, 40)),
}
PHASE_PLANE = "phase_plane/trajectory"

#: The quantities a SimulationResult provides (the commands exist only live / in bags).
SIMULATION_QUANTITIES = ("theta_r", "omega_r", "theta_b", "omega_b", "alpha_b", "T_m", "T_eb",
                         "T_fb", "theta_br", "omega_br", "stuck")


def entity(quantity: str) -> str:
    return SERIES[quantity][0]


def blueprint():
    """The default layout: the paper's figures (velocities, torques, phase plane, ...)."""
    import rerun.blueprint as rrb

    def series(origin: str, name: str):
        return rrb.TimeSeriesView(origin=origin, name=name)

    whole_run = rrb.VisibleTimeRange(TIMELINE, start=rrb.TimeRangeBoundary.infinite(),
                                     end=rrb.TimeRangeBoundary.cursor_relative())
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                series("velocities", "Angular velocities ω_r, ω_b [rad/s] (Figs. 2, 12)"),
                series("torques", "Torques T_m, T_eb, T_fb, command [N·m] (Figs. 3, 13)"),
                series("phase", "Stick/slip phase [1 = stuck]"),
                row_shares=[3, 3, 1],
            ),
            rrb.Vertical(
                rrb.Spatial2DView(origin="phase_plane",
                                  name="Phase plane x = θ_br [rad], y = ω_br [rad/s] (Figs. 9, 14)",
                                  time_ranges=[whole_run]),
                rrb.Tabs(
                    series("relative", "Relative angle θ_br [rad] / velocity ω_br [rad/s]"),
                    series("acceleration", "Bit acceleration α_b [rad/s²] (Fig. 3)"),
                    series("angles", "Angles θ_r, θ_b [rad]"),
                ),
                row_shares=[3, 2],
            ),
        ),
        collapse_panels=True,
    )


def log_styles(rec) -> None:
    """Static series names (with units) and colours, once per recording."""
    import rerun as rr

    for quantity, (path, name, colour) in SERIES.items():
        if quantity == "stuck":
            style = rr.SeriesLines(names=name, colors=[colour],
                                   interpolation_mode=rr.components.InterpolationMode.StepAfter)
        else:
            style = rr.SeriesLines(names=name, colors=[colour])
        rec.log(path, style, static=True)
    rec.log(PHASE_PLANE, rr.LineStrips2D.from_fields(colors=[(31, 119, 180)], radii=[-1.0]), static=True)


def open_recording(*, recording_id: str | None = None):
    """A new ``RecordingStream`` of this application (no sink attached yet)."""
    import rerun as rr

    return rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)


def _time_column(t_ns):
    import rerun as rr

    return rr.TimeColumn(TIMELINE, duration=np.asarray(t_ns, dtype=np.int64).astype("timedelta64[ns]"))


def send_series(rec, quantity: str, t_ns, values) -> None:
    """One batch of rows of one quantity: ``t_ns`` [ns of sim time], ``values`` [SI]."""
    import rerun as rr

    values = np.asarray(values, dtype=np.float64)
    if len(values) == 0:
        return
    rec.send_columns(entity(quantity), indexes=[_time_column(t_ns)],
                     columns=rr.Scalars.columns(scalars=values))


def phase_segments(theta_br, omega_br, previous: tuple[float, float] | None):
    """(n, 2, 2) segments from each point's predecessor to the point (the first starts at ``previous``)."""
    points = np.column_stack([np.asarray(theta_br, dtype=np.float64), np.asarray(omega_br, dtype=np.float64)])
    start = np.empty_like(points)
    start[1:] = points[:-1]
    start[0] = points[0] if previous is None else previous
    return np.stack([start, points], axis=1)


class PhasePlane:
    """Sends the (θ_br, ω_br) trajectory in batches, joining consecutive batches."""

    def __init__(self):
        self.previous: tuple[float, float] | None = None

    def send(self, rec, t_ns, theta_br, omega_br) -> None:
        import rerun as rr

        if len(theta_br) == 0:
            return
        segments = phase_segments(theta_br, omega_br, self.previous)
        self.previous = (float(segments[-1, 1, 0]), float(segments[-1, 1, 1]))
        rec.send_columns(PHASE_PLANE, indexes=[_time_column(t_ns)],
                         columns=rr.LineStrips2D.columns(strips=segments))  # (n, 2, 2): one strip per row


def send_frame(rec, t_ns, columns: Mapping[str, np.ndarray], phase: PhasePlane | None = None) -> None:
    """Rows sharing one time column: ``columns`` maps quantity names to arrays.

    ``theta_br``/``omega_br`` also feed the phase plane when ``phase`` is given.
    """
    for quantity, values in columns.items():
        send_series(rec, quantity, t_ns, values)
    if phase is not None and "theta_br" in columns and "omega_br" in columns:
        phase.send(rec, t_ns, columns["theta_br"], columns["omega_br"])


def seconds_to_ns(t) -> np.ndarray:
    """Simulation times [s] → integer nanoseconds (rounded, as ROS stamps are)."""
    return np.rint(np.asarray(t, dtype=np.float64) * 1e9).astype(np.int64)


def log_simulation(result, path, *, batch_rows: int = 10_000, recording_id: str | None = None) -> Path:
    """Write a :class:`~drillstring_sim.core.simulation.SimulationResult` to ``path`` (.rrd), blueprint included.

    Same entities, timeline and layout as the live bridge; ``sim_time`` is the
    result's ``t`` column.  Returns the path.
    """
    path = Path(path)
    rec = open_recording(recording_id=recording_id)
    rec.save(path, default_blueprint=blueprint())
    try:
        log_styles(rec)
        t_ns = seconds_to_ns(result.t)
        phase = PhasePlane()
        for start in range(0, len(t_ns), batch_rows):
            sl = slice(start, start + batch_rows)
            cols = {q: np.asarray(getattr(result, q))[sl].astype(np.float64) for q in SIMULATION_QUANTITIES}
            send_frame(rec, t_ns[sl], cols, phase)
    finally:
        rec.flush()
        rec.disconnect()
    return path


# --- reading back (tests, users' scripts) -----------------------------------------------------

def read_rrd(path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Temporal data of a recording: entity path (no leading '/') → (sim_time [ns], values).

    Scalar entities give values of shape (n,); the phase plane gives (n, 2, 2)
    segments.  Rows are sorted by time (stable).  Works on a file whose
    writer was killed (no footer): the readable prefix is returned.
    """
    import warnings

    from rerun.chunk import RrdReader

    parts: dict[str, list[tuple[np.ndarray, list]]] = {}
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="RRD file has no footer")  # killed writer: read the prefix
        chunks = list(RrdReader(str(path)).stream())
    for chunk in chunks:
        if chunk.is_static or TIMELINE not in chunk.timeline_names:
            continue
        batch = chunk.to_record_batch()
        names = batch.schema.names
        t = np.asarray(batch.column(TIMELINE).cast("int64").to_numpy(zero_copy_only=False))
        if "Scalars:scalars" in names:
            vals = [v[0] if v else np.nan for v in batch.column("Scalars:scalars").to_pylist()]
        elif "LineStrips2D:strips" in names:
            vals = [np.asarray(v[0], dtype=float) for v in batch.column("LineStrips2D:strips").to_pylist()]
        else:
            continue
        parts.setdefault(chunk.entity_path.lstrip("/"), []).append((t, vals))
    out = {}
    for path_, pieces in parts.items():
        t = np.concatenate([p[0] for p in pieces])
        vals = [v for p in pieces for v in p[1]]
        order = np.argsort(t, kind="stable")
        values = np.asarray(vals, dtype=float)
        out[path_] = (t[order], values[order])
    return out


def has_blueprint(path) -> bool:
    """True if the ``.rrd`` holds a blueprint store of this application."""
    import warnings

    from rerun.chunk import RrdReader

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="RRD file has no footer")
        return any(b.application_id == APPLICATION_ID for b in RrdReader(str(path)).blueprints())


def is_complete(path) -> bool:
    """True if the ``.rrd`` was closed properly (it has a footer with the chunk manifest)."""
    import warnings

    from rerun.chunk import RrdReader

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="RRD file has no footer")
        try:
            RrdReader(str(path)).store()
        except Exception:
            return False
    return True


# --- assembling rows from the topic contract (live bridge and bag conversion) ----------------

#: Quantities carried by joint_states (stamped): θ_r, ω_r, T_m (turntable), θ_b, ω_b, T_fb (bit).
JOINT_STATE_QUANTITIES = ("theta_r", "omega_r", "T_m", "theta_b", "omega_b", "T_fb", "theta_br", "omega_br")
#: Quantities only on stampless std_msgs topics (Float64 / Bool).
STAMPLESS_QUANTITIES = ("alpha_b", "T_eb", "stuck", "torque_cmd", "velocity_cmd")


class Assembler:
    """Turns the contract's messages into batched Rerun rows (no ROS types: plain values).

    ``joint_state`` rows carry their own stamp (``header.stamp``).  Float64/Bool
    messages carry none: each is given the stamp of the newest joint_states
    message *published* no later than it (publication times: DDS source
    timestamps live, MCAP ``publish_time`` in bags), which is exact when the
    plant publishes joint_states first in each step.  A stampless message is
    kept pending until a joint_states message published after it has arrived.
    At the end (:meth:`flush` with ``final=True``) the samples published
    after the newest joint_states belong to it if the stream has ended
    (``trailing="pair"``: a finished bag, publishers gone) and are dropped
    if it has not (``trailing="drop"``: the bridge stopped while the plant
    runs, so their own joint_states was never taken).  Samples that cannot be
    paired are counted in :attr:`unpaired` and dropped, never misstamped.
    """

    def __init__(self, joint_names=("turntable", "bit"), history: int = 20_000):
        self.joint_names = tuple(joint_names)
        self.history = history
        self.phase = PhasePlane()
        self._index_cache: dict[tuple, tuple[int, int] | None] = {}
        self._js_t: list[int] = []
        self._js_cols: list[tuple[float, ...]] = []
        self._hist_src = np.empty(0, dtype=np.int64)  # publication times of resolved joint_states
        self._hist_stamp = np.empty(0, dtype=np.int64)
        self._new_src: list[int] = []
        self._new_stamp: list[int] = []
        self._pending: dict[str, tuple[list[int], list[float]]] = {q: ([], []) for q in STAMPLESS_QUANTITIES}
        self.rows = {q: 0 for q in (*JOINT_STATE_QUANTITIES, *STAMPLESS_QUANTITIES)}
        self.unpaired = 0
        self.bad_joint_states = 0
        self.newest_published_ns: int | None = None  # newest joint_states received (publication time)

    def _indices(self, names) -> tuple[int, int] | None:
        key = tuple(names)
        if key not in self._index_cache:
            try:
                self._index_cache[key] = (key.index(self.joint_names[0]), key.index(self.joint_names[1]))
            except ValueError:
                self._index_cache[key] = None
        return self._index_cache[key]

    def joint_state(self, stamp_ns: int, published_ns: int, names, position, velocity, effort) -> bool:
        """One sensor_msgs/JointState; False (and counted) if it lacks the two joints."""
        idx = self._indices(names)
        if idx is None or len(position) < 2 or len(velocity) < 2 or len(effort) < 2:
            self.bad_joint_states += 1
            return False
        r, b = idx
        tr, wr, Tm = position[r], velocity[r], effort[r]
        tb, wb, Tf = position[b], velocity[b], effort[b]
        self._js_t.append(stamp_ns)
        self._js_cols.append((tr, wr, Tm, tb, wb, Tf, tb - tr, wb - wr))
        self._new_src.append(published_ns)
        self._new_stamp.append(stamp_ns)
        if self.newest_published_ns is None or published_ns > self.newest_published_ns:
            self.newest_published_ns = published_ns
        return True

    def scalar(self, quantity: str, published_ns: int, value: float) -> None:
        """One stampless sample (Float64 data, or Bool as 0/1) of ``quantity``."""
        src, vals = self._pending[quantity]
        src.append(published_ns)
        vals.append(float(value))

    def pending(self) -> int:
        return len(self._js_t) + sum(len(v[0]) for v in self._pending.values())

    def pending_rows(self) -> int:
        """Rows of the longest buffered series (the rows of the biggest chunk the next flush may send)."""
        return max(len(self._js_t), *(len(v[0]) for v in self._pending.values()))

    def flush(self, rec, final: bool = False, trailing: str = "pair") -> int:
        """Send everything resolvable (with ``final``: everything); returns the number of rows sent."""
        if trailing not in ("pair", "drop"):
            raise ValueError(f"trailing={trailing!r}: expected 'pair' or 'drop'")
        sent = 0
        if self._js_t:
            t = np.asarray(self._js_t, dtype=np.int64)
            data = np.asarray(self._js_cols, dtype=np.float64).T
            self._js_t, self._js_cols = [], []
            cols = {q: data[i] for i, q in enumerate(JOINT_STATE_QUANTITIES)}
            send_frame(rec, t, cols, self.phase)
            for q in JOINT_STATE_QUANTITIES:
                self.rows[q] += len(t)
            sent += len(t)
        if self._new_src:
            src = np.asarray(self._new_src, dtype=np.int64)
            stamp = np.asarray(self._new_stamp, dtype=np.int64)
            self._new_src, self._new_stamp = [], []
            self._hist_src = np.concatenate([self._hist_src, src])[-self.history:]
            self._hist_stamp = np.concatenate([self._hist_stamp, stamp])[-self.history:]
            if len(self._hist_src) > 1 and np.any(np.diff(self._hist_src) < 0):
                order = np.argsort(self._hist_src, kind="stable")
                self._hist_src, self._hist_stamp = self._hist_src[order], self._hist_stamp[order]
        newest = self._hist_src[-1] if len(self._hist_src) else None
        for quantity, (src_l, vals_l) in self._pending.items():
            if not src_l:
                continue
            src = np.asarray(src_l, dtype=np.int64)
            vals = np.asarray(vals_l, dtype=np.float64)
            ready = np.ones(len(src), dtype=bool) if (final or newest is None) else src <= newest
            if newest is None:
                if final or len(src) > self.history:
                    cut = len(src) if final else len(src) - self.history
                    self.unpaired += cut
                    self._pending[quantity] = (src_l[cut:], vals_l[cut:])
                continue
            if not final and not ready.all():
                keep = ~ready
                self._pending[quantity] = (src[keep].tolist(), vals[keep].tolist())
                src, vals = src[ready], vals[ready]
            else:
                self._pending[quantity] = ([], [])
            j = np.searchsorted(self._hist_src, src, side="right") - 1
            paired = j >= 0
            if final and trailing == "drop":
                paired &= src <= newest
            self.unpaired += int((~paired).sum())
            if not paired.any():
                continue
            t = self._hist_stamp[j[paired]]
            send_series(rec, quantity, t, vals[paired])
            self.rows[quantity] += int(paired.sum())
            sent += int(paired.sum())
        return sent
