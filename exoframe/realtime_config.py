"""The profile's ``[realtime]`` table: how this operator's paced runs take the machine (scheduling, CPU placement,
locked memory, the collector). ``exoframe run`` flags override each field; see :mod:`exoframe.runtime.placement`
and :mod:`exoframe.runtime.realtime`.

Example::

    [realtime]
    mode = "auto"        # auto | require | off (--realtime)
    priority = 80        # SCHED_FIFO priority, 1-99 (--realtime-priority)
    loop_cpu = 1         # the loop thread's CPU (--loop-cpu); absent: not placed
    side_cpus = [0]      # the side processes' CPUs (--side-cpus); absent: all CPUs but loop_cpu
    mlock = true         # lock memory on a paced clock (mlockall)
    gc_freeze = true     # freeze start-up's objects and disable the collector during the loop
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator


class RealtimeConfig(BaseModel):
    """The ``[realtime]`` table (module docstring); absent fields take these defaults."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    mode: Literal["auto", "require", "off"] = "auto"
    priority: int = Field(80, ge=1, le=99, description="SCHED_FIFO priority of the loop thread, 1-99")
    loop_cpu: int | None = Field(None, ge=0, description="the loop thread's CPU number; None: not placed")
    side_cpus: list[int] | None = Field(None, min_length=1, description="CPUs of the side processes; None: the rest")
    mlock: bool = True
    gc_freeze: bool = True

    @model_validator(mode="after")
    def _side_apart(self) -> "RealtimeConfig":
        if self.side_cpus is not None:
            if self.loop_cpu is None:
                raise ValueError("side_cpus needs loop_cpu (the side processes go on the CPUs the loop leaves)")
            if self.loop_cpu in self.side_cpus:
                raise ValueError(f"side_cpus {self.side_cpus} include loop_cpu {self.loop_cpu}; allowed: CPUs "
                                 f"other than the loop's")
            if any(c < 0 for c in self.side_cpus):
                raise ValueError("side_cpus: CPU numbers are >= 0")
        return self
