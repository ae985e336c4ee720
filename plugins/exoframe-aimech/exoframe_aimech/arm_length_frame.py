"""The arm-length ADC node's CAN frame: two sliding-rheostat voltages and the hardware e-stop.

Layout (11-bit standard id, default 0x0A0, DLC 8, sent by the node at 100 Hz on the DAMIAO bus):

| byte | content |
|---|---|
| 0-1 | upper-arm rheostat voltage, u16 little-endian, units of 100 uV (0 .. 6.5535 V) |
| 2-3 | forearm rheostat voltage, u16 little-endian, units of 100 uV |
| 4 | flags: bit 0 e-stop pressed (its normally-closed loop is open), bit 1 ADC over-range / fault |
| 5 | rolling counter 0..255 (the host counts skipped frames) |
| 6 | reserved, 0 |
| 7 | CRC-8 (polynomial 0x07, init 0x00, no reflection) over bytes 0..6 |

The voltage becomes a length through the profile's calibration fit L_mm = slope * V + intercept.
"""

from __future__ import annotations

from typing import NamedTuple

from exoframe.exceptions import ExoframeError

DEFAULT_CAN_ID = 0x0A0
VOLT_UNIT_V = 100e-6
FLAG_ESTOP = 0x01
FLAG_ADC_FAULT = 0x02


class ArmLengthFrameError(ExoframeError, ValueError):
    """A frame that is not a valid ADC-node frame (wrong length or CRC)."""


class ArmLengthReading(NamedTuple):
    """A decoded ADC frame: voltages (V), e-stop and ADC-fault flags, rolling counter."""

    upper_v: float
    forearm_v: float
    estop: bool
    adc_fault: bool
    counter: int


def _crc8_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        c = byte
        for _ in range(8):
            c = ((c << 1) ^ 0x07) & 0xFF if c & 0x80 else (c << 1) & 0xFF
        table.append(c)
    return tuple(table)


_CRC8 = _crc8_table()


def crc8(data: bytes) -> int:
    """CRC-8/SMBUS (poly 0x07, init 0) of ``data``."""
    c = 0
    for b in data:
        c = _CRC8[c ^ b]
    return c


def _volts_u16(v: float) -> int:
    if v != v:
        raise ValueError("cannot encode NaN voltage")
    return min(0xFFFF, max(0, int(v / VOLT_UNIT_V)))


def encode(upper_v: float, forearm_v: float, estop: bool, counter: int, adc_fault: bool = False,
           can_id: int = DEFAULT_CAN_ID) -> tuple[int, bool, bytes]:
    """An ADC-node frame (the node's side; used by the simulator and tests). Voltages clamp to 0..6.5535 V."""
    u = _volts_u16(upper_v)
    f = _volts_u16(forearm_v)
    body = bytes((u & 0xFF, u >> 8, f & 0xFF, f >> 8,
                  (FLAG_ESTOP if estop else 0) | (FLAG_ADC_FAULT if adc_fault else 0), counter & 0xFF, 0))
    return can_id, False, body + bytes((crc8(body),))


def decode(data: bytes) -> ArmLengthReading:
    """Decode an ADC-node frame; raises :class:`ArmLengthFrameError` on a wrong length or a CRC mismatch."""
    if len(data) != 8:
        raise ArmLengthFrameError(f"arm-length frame must have 8 bytes, got {len(data)}")
    if crc8(bytes(data[:7])) != data[7]:
        raise ArmLengthFrameError(f"arm-length frame CRC mismatch: got 0x{data[7]:02X}, "
                                  f"computed 0x{crc8(bytes(data[:7])):02X}")
    return ArmLengthReading((data[0] | data[1] << 8) * VOLT_UNIT_V, (data[2] | data[3] << 8) * VOLT_UNIT_V,
                            bool(data[4] & FLAG_ESTOP), bool(data[4] & FLAG_ADC_FAULT), data[5])
