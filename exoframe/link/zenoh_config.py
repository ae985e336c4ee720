"""Configuration of a Zenoh link: validated once at start-up (pydantic), turned into a ``zenoh.Config``.

Stations talk peer-to-peer over explicit TCP/TLS endpoints; multicast and gossip scouting are off, so a
station talks only to the endpoints it was given (and to peers that connect to its listen endpoints and pass
authentication). Shared memory is off: the link behaves the same on one host as across two.
"""

from __future__ import annotations

import json
import re
import zlib

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from exoframe.exceptions import ConfigError, LinkError
from exoframe.link.security import SecurityConfig, access_control

_ENDPOINT = re.compile(r"^(?:(?P<proto>tcp|tls)/)?(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(?P<port>\d{1,5})$")
_SESSION = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


class LinkConfigError(LinkError, ConfigError):
    """A Zenoh link setting is malformed; the message names the setting and what is allowed."""


class ZenohLinkConfig(BaseModel):
    """Everything one station needs to open its end of a Zenoh link."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    session: str = Field(description="session name shared by both stations; letters, digits, '-', '_' (<= 64)")
    listen: tuple[str, ...] = Field(default=(), description="endpoints to listen on, 'host:port' (or tcp/ tls/)")
    connect: tuple[str, ...] = Field(default=(), description="endpoints of the other station, 'host:port'")
    security: SecurityConfig = Field(description="authentication; mode 'insecure' must be chosen explicitly")
    stale_after_s: float = Field(default=0.1, gt=0.0, le=10.0,
                                 description="records older than this (offset-corrected one-way age, s) are dropped")
    low_latency: bool = Field(default=True, description="Zenoh low-latency transport (no batching; both sides "
                                                        "must agree)")
    key_prefix: str = Field(default="exoframe", pattern=r"^[A-Za-z0-9_-]+(/[A-Za-z0-9_-]+)*$",
                            description="key-expression prefix; streams are <prefix>/<session>/m2s and /s2m")
    rx_capacity: int = Field(default=256, ge=1, le=65536,
                             description="records buffered between polls before the oldest are dropped")
    connect_retry_ms: int = Field(default=200, ge=10, le=60000, description="reconnect period, ms")

    @field_validator("session")
    @classmethod
    def _session_name(cls, v: str) -> str:
        if not _SESSION.match(v):
            raise ValueError(f"session name {v!r}: use 1-64 letters, digits, '-' or '_'")
        return v

    @field_validator("listen", "connect")
    @classmethod
    def _endpoints(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        for e in v:
            if not _ENDPOINT.match(e) or not 0 < int(_ENDPOINT.match(e)["port"]) < 65536:
                raise ValueError(f"endpoint {e!r}: expected 'host:port', 'tcp/host:port' or 'tls/host:port' "
                                 "with port 1-65535 (IPv6 as [addr]:port)")
        return v

    @model_validator(mode="after")
    def _has_endpoint(self) -> "ZenohLinkConfig":
        if not self.listen and not self.connect:
            raise ValueError("give at least one listen or connect endpoint")
        for e in self.listen + self.connect:
            proto = _ENDPOINT.match(e)["proto"]
            if proto is not None and proto != self.security.protocol:
                raise ValueError(f"endpoint {e!r} says {proto} but security mode {self.security.mode!r} uses "
                                 f"{self.security.protocol}; write it as 'host:port'")
        return self

    # derived --------------------------------------------------------------------------------------------
    @property
    def session_id(self) -> int:
        """u32 session identifier carried in every record: CRC-32 of the session name."""
        return zlib.crc32(self.session.encode())

    @property
    def key_master_to_slave(self) -> str:
        """Key expression of the MasterSample stream."""
        return f"{self.key_prefix}/{self.session}/m2s"

    @property
    def key_slave_to_master(self) -> str:
        """Key expression of the SlaveReport stream."""
        return f"{self.key_prefix}/{self.session}/s2m"

    def locators(self, endpoints: tuple[str, ...]) -> list[str]:
        """Zenoh locators (``tcp/host:port`` or ``tls/host:port``) for ``endpoints``."""
        proto = self.security.protocol
        out = []
        for e in endpoints:
            m = _ENDPOINT.match(e)
            out.append(f"{proto}/{m['host']}:{m['port']}")
        return out


def build_zenoh_config(cfg: ZenohLinkConfig):
    """A ``zenoh.Config`` for this station: peer mode, explicit endpoints, no scouting, security applied."""
    import zenoh

    settings: dict[str, object] = {
        "mode": "peer",
        "listen/endpoints": cfg.locators(cfg.listen),
        "connect/endpoints": cfg.locators(cfg.connect),
        "connect/retry": {"period_init_ms": cfg.connect_retry_ms, "period_max_ms": max(cfg.connect_retry_ms, 1000),
                          "period_increase_factor": 1.5},
        "scouting/multicast/enabled": False,
        "scouting/gossip/enabled": False,
        "transport/shared_memory/enabled": False,
        "transport/unicast/lowlatency": cfg.low_latency,
        # low-latency transport carries no QoS lanes; with batching (low_latency off) keep priorities
        "transport/unicast/qos/enabled": not cfg.low_latency,
    }
    settings.update(cfg.security.zenoh_settings())
    if cfg.security.tls is not None:
        acl = access_control(cfg.security.tls, cfg.key_prefix)
        if acl is not None:
            settings["access_control"] = acl
    zc = zenoh.Config()
    for key, value in settings.items():
        try:
            zc.insert_json5(key, json.dumps(value))
        except Exception as e:  # zenoh raises its own ZError; name the offending key
            raise LinkConfigError(f"zenoh config {key} = {value!r} rejected: {e}") from e
    return zc


def free_loopback_port() -> int:
    """A TCP port on 127.0.0.1 that is free right now (bind port 0, read it, release it)."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
