"""Shared set-up for the aimech tests: a config on unique virtual channels and a running simulator."""

from __future__ import annotations

import uuid

from exoframe_aimech.config import AimechConfig

FITS = ((20.0, 280.0), (16.0, 220.0))


def sim_config(**over) -> AimechConfig:
    tag = uuid.uuid4().hex[:8]
    # the motors' own CAN timeout at 0.4 s (not 0.1 s): a loaded CI machine can pause a test thread for
    # 100 ms, which would (correctly) stop the simulated motors mid-test
    data = {"simulate": True, "reply_timeout_s": 0.05, "request_timeout_s": 0.2, "scan_ids": [1, 12],
            "motor_can_timeout_s": 0.4,
            "simulator": {"operator": "none"},
            "buses": [{"name": "rs", "interface": "virtual", "channel": f"rs-{tag}"},
                      {"name": "dm", "interface": "virtual", "channel": f"dm-{tag}"}]}
    data.update(over)
    return AimechConfig.model_validate(data)
