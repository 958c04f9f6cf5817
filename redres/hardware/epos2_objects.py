"""What the EPOS2 backend and the simulated EPOS2 drives agree on: object indices, the
CiA-402 controlword and statusword, the PDO plan, buffer-status bits and EMCY codes
(maxon's EPOS2 Firmware Specification and Application Note "Interpolation Position Mode")."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

EDS = Path(str(resources.files("redres") / "hardware" / "epos2_sim.eds"))
"""redres's own minimal EDS of the objects used (not maxon's)."""

# objects
CONTROLWORD, STATUSWORD = 0x6040, 0x6041
MODE, MODE_DISPLAY = 0x6060, 0x6061
POSITION_DEMAND, POSITION_ACTUAL = 0x6062, 0x6064
FOLLOWING_ERROR_WINDOW, FOLLOWING_ERROR_ACTUAL = 0x6065, 0x20F4
TARGET_POSITION, HOME_OFFSET, SOFTWARE_LIMITS = 0x607A, 0x607C, 0x607D
MAX_PROFILE_VELOCITY, PROFILE_VELOCITY, PROFILE_ACCELERATION, PROFILE_DECELERATION = 0x607F, 0x6081, 0x6083, 0x6084
QUICK_STOP_DECELERATION, MAX_ACCELERATION, HOMING_METHOD = 0x6085, 0x60C5, 0x6098
IPM_SUBMODE, IPM_DATA_CONFIGURATION, IPM_RECORD, IPM_BUFFER = 0x60C0, 0x60C4, 0x20C1, 0x20C4
SENSOR = 0x2210
CONSUMER_HEARTBEAT, PRODUCER_HEARTBEAT = 0x1016, 0x1017

MODE_PPM, MODE_HOMING, MODE_IPM = 1, 6, 7

# controlword commands
SHUTDOWN, SWITCH_ON, ENABLE_OPERATION = 0x0006, 0x0007, 0x000F
QUICK_STOP, DISABLE_VOLTAGE, FAULT_RESET = 0x0002, 0x0000, 0x0080
START = 0x001F  # enable operation and bit 4: start IPM / new set-point / start homing
NEW_SET_POINT_IMMEDIATE = 0x003F
HALT = 0x010F  # enable operation with bit 8

# statusword: (mask, value) of the CiA-402 states, and bits
STATES = {"not ready": (0x4F, 0x00), "switch on disabled": (0x4F, 0x40), "ready to switch on": (0x6F, 0x21),
          "switched on": (0x6F, 0x23), "operation enabled": (0x6F, 0x27), "quick stop active": (0x6F, 0x07),
          "fault reaction active": (0x4F, 0x0F), "fault": (0x4F, 0x08)}
FAULT_BIT, TARGET_REACHED, MODE_BIT_12, MODE_BIT_13 = 0x0008, 0x0400, 0x1000, 0x2000


def state_of(statusword: int) -> str:
    """The CiA-402 state a statusword shows."""
    return next((name for name, (mask, value) in STATES.items() if statusword & mask == value), "unknown")


# buffer status 0x20C4:1
UNDERFLOW_WARNING, OVERFLOW_WARNING = 0x0001, 0x0002
UNDERFLOW_ERROR, OVERFLOW_ERROR = 0x0100, 0x0200
BUFFER_ENABLED, IPM_ACTIVE = 0x4000, 0x8000

# PDO plan: (communication index, mapping index, default COB-ID base, [(index, sub, bits)])
RPDO_RECORD = (0x1400, 0x1600, 0x200, [(IPM_RECORD, 0, 64)])
RPDO_CONTROL = (0x1401, 0x1601, 0x300, [(CONTROLWORD, 0, 16)])
TPDO_STATE = (0x1800, 0x1A00, 0x180, [(STATUSWORD, 0, 16), (POSITION_ACTUAL, 0, 32)])
TPDO_BUFFER = (0x1801, 0x1A01, 0x280, [(IPM_BUFFER, 1, 16), (FOLLOWING_ERROR_ACTUAL, 0, 16)])

EMCY = {0x0000: "error reset", 0x1000: "generic error", 0x2310: "over-current", 0x3210: "over-voltage",
        0x3220: "under-voltage", 0x4210: "over-temperature", 0x5113: "supply voltage too low",
        0x6100: "internal software error", 0x7320: "position sensor error", 0x8110: "CAN overrun",
        0x8111: "CAN overrun", 0x8120: "CAN passive mode", 0x8130: "heartbeat or node guarding lost",
        0x8150: "CAN transmit COB-ID collision", 0x81FD: "CAN bus off", 0x81FE: "CAN Rx queue overflow",
        0x81FF: "CAN Tx queue overflow", 0x8210: "PDO length error", 0x8611: "following error",
        0xFF01: "hall sensor error", 0xFF02: "index processing error", 0xFF03: "encoder resolution error",
        0xFF04: "hall sensor not found", 0xFF06: "negative limit switch", 0xFF07: "positive limit switch",
        0xFF08: "hall angle detection error", 0xFF09: "software position limit",
        0xFF0A: "position sensor breach", 0xFF0B: "system overloaded", 0xFF0C: "interpolated position mode error",
        0xFF0D: "auto-tuning identification error"}


FAULTS = ("emcy", "heartbeat-loss", "underflow", "following-error")
"""The faults the simulated drives can inject (:mod:`redres.hardware.simulated_drive`)."""


def emcy_text(code: int) -> str:
    """``EMCY 0x8611 following error``: an emergency code and what it means."""
    return f"EMCY 0x{code:04X} {EMCY.get(code, 'device-specific error')}"
