"""CAN bus load from frame bit lengths, with the worst case of bit stuffing.

Classical CAN 2.0 frame with n data bytes (bits on the wire, before stuffing):

    standard (11-bit id):  1 SOF + 11 id + RTR + IDE + r0 + 4 DLC + 8n + 15 CRC  = 34 + 8n stuffable,
                           + 1 CRC delimiter + 2 ACK + 7 EOF + 3 intermission   = 47 + 8n in all
    extended (29-bit id):  54 + 8n stuffable, 67 + 8n in all

A stuff bit follows every 5 equal bits of the stuffable part, so at worst floor((stuffable - 1) / 4) extra bits.
One tick costs each motor a command and a reply (DLC 8); the ADC node adds its frames at its own rate.
"""

from __future__ import annotations

from dataclasses import dataclass

from exoframe.exceptions import ConfigError
from exoframe_aimech.config import MOTOR_PROTOCOL, AimechConfig


def frame_bits(n_bytes: int = 8, extended: bool = False, worst_case_stuffing: bool = True) -> int:
    """Bits one classical CAN frame occupies on the wire, including the 3-bit intermission."""
    if not 0 <= n_bytes <= 8:
        raise ValueError(f"classical CAN carries 0..8 data bytes, got {n_bytes}")
    stuffable = (54 if extended else 34) + 8 * n_bytes
    total = (67 if extended else 47) + 8 * n_bytes
    return total + ((stuffable - 1) // 4 if worst_case_stuffing else 0)


@dataclass(frozen=True)
class BusLoad:
    """Load of one bus at a tick rate."""

    bus: str
    bitrate: int
    rate_hz: float
    frames_per_tick: int
    bits_per_tick_nominal: int
    bits_per_tick_worst: int
    other_bits_per_s_nominal: float
    other_bits_per_s_worst: float

    @property
    def wire_time_us_nominal(self) -> float:
        """Wire time of one tick's frames without stuffing, µs."""
        return self.bits_per_tick_nominal / self.bitrate * 1e6

    @property
    def wire_time_us_worst(self) -> float:
        """Wire time of one tick's frames with worst-case stuffing, µs."""
        return self.bits_per_tick_worst / self.bitrate * 1e6

    @property
    def load_nominal(self) -> float:
        """Fraction of capacity used without stuffing."""
        return (self.bits_per_tick_nominal * self.rate_hz + self.other_bits_per_s_nominal) / self.bitrate

    @property
    def load_worst(self) -> float:
        """Fraction of capacity used with worst-case stuffing."""
        return (self.bits_per_tick_worst * self.rate_hz + self.other_bits_per_s_worst) / self.bitrate

    def line(self) -> str:
        """One human-readable line with the numbers."""
        return (f"bus {self.bus}: {self.frames_per_tick} frames/tick at {self.rate_hz:g} Hz, "
                f"{self.wire_time_us_nominal:.0f}-{self.wire_time_us_worst:.0f} us/tick on the wire, "
                f"load {100 * self.load_nominal:.1f} % nominal / {100 * self.load_worst:.1f} % worst case "
                f"of {self.bitrate / 1e6:g} Mbit/s")


def bus_loads(config: AimechConfig, rate_hz: float) -> list[BusLoad]:
    """The load of every configured bus at ``rate_hz`` (one command + one reply per motor per tick)."""
    out = []
    for b in config.buses:
        nom = worst = frames = 0
        for j in config.joints:
            if j.bus != b.name:
                continue
            ext = MOTOR_PROTOCOL[j.motor] == "robstride"
            nom += 2 * frame_bits(8, ext, False)
            worst += 2 * frame_bits(8, ext, True)
            frames += 2
        o_nom = o_worst = 0.0
        if config.arm_sensor is not None and config.arm_sensor.bus == b.name:
            o_nom = config.arm_sensor.rate_hz * frame_bits(8, False, False)
            o_worst = config.arm_sensor.rate_hz * frame_bits(8, False, True)
        out.append(BusLoad(b.name, b.bitrate, rate_hz, frames, nom, worst, o_nom, o_worst))
    return out


class BusOverloadError(ConfigError):
    """A configuration whose tick traffic exceeds a bus's capacity; the message has the numbers."""


def check_bus_load(config: AimechConfig, rate_hz: float) -> list[BusLoad]:
    """Raise :class:`BusOverloadError` if any bus exceeds 100 % (worst case or nominal, per the config)."""
    loads = bus_loads(config, rate_hz)
    worst = config.bus_load_check == "worst_case"
    over = [bl for bl in loads if (bl.load_worst if worst else bl.load_nominal) > 1.0]
    if over:
        lines = "\n".join("  " + bl.line() for bl in loads)
        kind = "worst-case (bit-stuffed)" if worst else "nominal"
        raise BusOverloadError(
            f"{rate_hz:g} Hz exceeds the {kind} capacity of bus {', '.join(bl.bus for bl in over)}:\n{lines}\n"
            f"lower the rate, split the motors over more buses, or set bus_load_check = 'nominal' "
            f"(accepts the no-stuffing estimate)")
    return loads


def load_table(config: AimechConfig, rates_hz=(500.0, 1000.0)) -> str:
    """Load lines for the configured buses and for everything on one bus, at each rate."""
    from exoframe_aimech.config import BusConfig

    single = config.model_copy(update={
        "buses": [BusConfig(name="one", interface=config.buses[0].interface, channel=config.buses[0].channel,
                            bitrate=config.buses[0].bitrate)],
        "joints": [j.model_copy(update={"bus": "one"}) for j in config.joints],
        "arm_sensor": (config.arm_sensor.model_copy(update={"bus": "one"}) if config.arm_sensor else None)})
    rows = []
    for rate in rates_hz:
        for label, cfg in (("configured buses", config), ("all on one bus", single)):
            rows.append(f"{rate:g} Hz, {label}:")
            rows += ["  " + bl.line() for bl in bus_loads(cfg, rate)]
    return "\n".join(rows)
