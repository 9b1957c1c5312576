"""How the plant is driven and clocked: the non-physical plant-node parameters.

These are plain, validated values shared by the offline CLI and the plant
node (which declares each of them as a ROS parameter).
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

from drillstring_sim.core.validation import as_numbers, invalid, reject_unknown, require

CHOICES = {
    "drive_mode": ("torque", "velocity"),
    "clock_mode": ("realtime", "lockstep"),
    "command_fallback": ("zero", "hold"),
}


@dataclass(frozen=True)
class PlantSettings:
    """Drive, rate and clocking of the plant (SI units in the names)."""

    drive_mode: str = "torque"  # torque: motor torque input; velocity: prescribed ω_r
    torque_nm: float = 10000.0  # open-loop motor torque (paper §3: 10 kN·m)
    velocity_rad_s: float = 5.0  # open-loop turntable velocity (paper §3.2: 5 rad/s)
    rate_hz: float = 100.0  # publication and control rate
    max_step_s: float = 0.01  # longest RK4 sub-step inside one control period
    clock_mode: str = "realtime"  # realtime: paced by the wall clock; lockstep: waits for commands
    real_time_factor: float = 1.0  # simulated seconds per wall-clock second (realtime mode)
    command_timeout_s: float = 0.5  # silence after which command_fallback applies
    command_fallback: str = "zero"  # zero: motor torque 0; hold: keep the last command
    max_torque_nm: float = 50000.0  # commands beyond ±this are clamped

    def __post_init__(self) -> None:
        as_numbers(self, CHOICES, finite=True)
        require(self, ("rate_hz", "max_step_s", "real_time_factor", "command_timeout_s", "max_torque_nm"), "> 0")
        if self.rate_hz > 1000.0:
            raise invalid("rate_hz", self.rate_hz, "must be at most 1000 Hz")
        if abs(self.torque_nm) > self.max_torque_nm:
            raise invalid("torque_nm", self.torque_nm, f"exceeds max_torque_nm={self.max_torque_nm!r}",
                          "max_torque_nm")

    @property
    def period_s(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def open_loop_command(self) -> float:
        """The open-loop input: torque [N·m] or velocity [rad/s] by drive mode."""
        return self.torque_nm if self.drive_mode == "torque" else self.velocity_rad_s

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    @classmethod
    def from_mapping(cls, values, *, base: "PlantSettings | None" = None,
                     ignore_unknown: bool = False) -> "PlantSettings":
        known = cls.names()
        if not ignore_unknown:
            reject_unknown("plant setting", values, known)
        return replace(base if base is not None else cls(), **{k: v for k, v in values.items() if k in known})
