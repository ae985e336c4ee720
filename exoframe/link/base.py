"""The link interface: each station holds one end and sees only the other side's records.

A master end sends :class:`~exoframe.messages.MasterSample` and polls :class:`~exoframe.messages.SlaveReport`;
a slave end the reverse. ``poll_*`` copies the freshest accepted record into the caller's preallocated one and
returns True only when a new record arrived since the last poll. Nothing else crosses.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

from exoframe.messages import MasterSample, SlaveReport


class MasterLinkEnd(ABC):
    """The master station's end of a link."""

    @abstractmethod
    def send_sample(self, sample: MasterSample, t_s: float) -> None:
        """Send ``sample`` (its header already filled) at sender time ``t_s``."""

    @abstractmethod
    def poll_report(self, out: SlaveReport, t_s: float) -> bool:
        """Copy the newest fresh report into ``out``; True if one arrived since the last poll."""

    def stats(self) -> dict:
        """Link health numbers (sent, received, lost, ...)."""
        return {}

    def close(self) -> None:
        """Release the link."""


class SlaveLinkEnd(ABC):
    """The slave station's end of a link."""

    @abstractmethod
    def send_report(self, report: SlaveReport, t_s: float) -> None:
        """Send ``report`` at sender time ``t_s``."""

    @abstractmethod
    def poll_sample(self, out: MasterSample, t_s: float) -> bool:
        """Copy the newest fresh sample into ``out``; True if one arrived since the last poll."""

    def stats(self) -> dict:
        """Link health numbers."""
        return {}

    def close(self) -> None:
        """Release the link."""
