"""Link security: Zenoh TLS with mutual certificate authentication, and/or Zenoh user/password authentication.

A lab's first set-up is ``exoframe link make-certs DIR``: one certificate authority and one certificate per
station (``master``, ``slave``), each valid both as TLS server and client so either station can listen or
connect. Both stations trust only that CA; a process without a certificate signed by it cannot open a
session with either station, so it can neither publish samples that reach the slave nor read the streams.

Plain TCP is allowed only with ``mode = "insecure"``, written out explicitly, and warns when opened.

The security config is a small frozen pydantic model, read from a TOML file (``load_security``) or from a
profile table (``SecurityConfig.model_validate``)::

    mode = "mtls"                 # "mtls" | "usrpwd" | "mtls+usrpwd" | "insecure"
    [tls]
    ca_cert = "certs/ca.pem"      # paths relative to the file's folder
    cert = "certs/slave.pem"
    key = "certs/slave.key"
    [usrpwd]
    user = "slave"
    password_file = "secrets/slave.pw"
    dictionary_file = "secrets/users.txt"   # "user:password" lines this station accepts
"""

from __future__ import annotations

import datetime as _dt
import ipaddress
import os
import shutil
import tempfile
import tomllib
import warnings
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from exoframe.exceptions import ConfigError, LinkError

#: station names ``make_certs`` issues certificates for by default
DEFAULT_STATIONS = ("master", "slave")
#: names every station certificate is valid for, besides any ``--host`` given
DEFAULT_HOSTS = ("localhost", "127.0.0.1", "::1")


class SecurityError(LinkError, ConfigError):
    """The link security configuration is missing, contradictory or points at unreadable files."""


class InsecureLinkWarning(UserWarning):
    """Emitted when a link is opened over plain TCP without authentication."""


class _Strict(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class TlsFiles(_Strict):
    """PEM files for mutual TLS: the CA both stations trust, and this station's certificate and key."""

    ca_cert: Path = Field(description="PEM certificate of the lab CA (trust root)")
    cert: Path = Field(description="PEM certificate of this station, signed by the CA")
    key: Path = Field(description="PEM private key of this station")
    verify_name: bool = Field(default=True, description="check the peer certificate names the host connected to")
    peer_common_name: str | None = Field(
        default=None, min_length=1,
        description="common name the other station's certificate must carry (e.g. 'exoframe master'); with "
                    "peer_role, Zenoh access control admits only that certificate, and only to its role's stream")
    peer_role: Literal["master", "slave"] | None = Field(
        default=None, description="role of the other station: 'master' (publishes m2s) or 'slave' (publishes s2m)")

    @model_validator(mode="after")
    def _peer_binding_complete(self) -> "TlsFiles":
        if (self.peer_common_name is None) != (self.peer_role is None):
            raise ValueError("give both tls.peer_common_name and tls.peer_role (the certificate binding of the "
                             "other station), or neither")
        return self


class UsrPwd(_Strict):
    """Zenoh user/password authentication: this station's credentials and the users it accepts."""

    user: str = Field(min_length=1, description="this station's user name")
    password: str | None = Field(default=None, min_length=1, description="password (prefer password_file)")
    password_file: Path | None = Field(default=None, description="file holding the password on its first line")
    dictionary_file: Path = Field(description="file of 'user:password' lines this station accepts")

    @model_validator(mode="after")
    def _one_password(self) -> "UsrPwd":
        if (self.password is None) == (self.password_file is None):
            raise ValueError("give exactly one of usrpwd.password or usrpwd.password_file")
        return self

    def resolved_password(self) -> str:
        """The password, read from ``password_file`` if that is how it was given."""
        if self.password is not None:
            return self.password
        try:
            pw = Path(self.password_file).read_text().splitlines()[0].strip()
        except (OSError, IndexError) as e:
            raise SecurityError(f"usrpwd.password_file {self.password_file}: cannot read a password ({e})") from e
        if not pw:
            raise SecurityError(f"usrpwd.password_file {self.password_file}: first line is empty")
        return pw


class SecurityConfig(_Strict):
    """How a Zenoh link authenticates. ``mode`` must be given; ``insecure`` is plain TCP and warns."""

    mode: Literal["mtls", "usrpwd", "mtls+usrpwd", "insecure"] = Field(
        description="mtls: TLS with client and server certificates; usrpwd: Zenoh user/password over TCP; "
                    "mtls+usrpwd: both; insecure: plain TCP, no authentication (warns)")
    tls: TlsFiles | None = None
    usrpwd: UsrPwd | None = None

    @model_validator(mode="after")
    def _sections_match_mode(self) -> "SecurityConfig":
        wants_tls = self.mode in ("mtls", "mtls+usrpwd")
        wants_pw = self.mode in ("usrpwd", "mtls+usrpwd")
        if wants_tls and self.tls is None:
            raise ValueError(f"mode {self.mode!r} needs a [tls] section (ca_cert, cert, key)")
        if wants_pw and self.usrpwd is None:
            raise ValueError(f"mode {self.mode!r} needs a [usrpwd] section (user, password_file, dictionary_file)")
        if not wants_tls and self.tls is not None:
            raise ValueError(f"mode {self.mode!r} does not use TLS: remove [tls] or choose mode 'mtls'")
        if not wants_pw and self.usrpwd is not None:
            raise ValueError(f"mode {self.mode!r} does not use user/password: remove [usrpwd] or choose 'usrpwd'")
        return self

    @property
    def protocol(self) -> str:
        """Zenoh locator protocol: ``tls`` or ``tcp``."""
        return "tls" if self.tls is not None else "tcp"

    def check_files(self) -> None:
        """Raise :class:`SecurityError` naming any configured file that is not readable."""
        paths = []
        if self.tls is not None:
            paths += [("tls.ca_cert", self.tls.ca_cert), ("tls.cert", self.tls.cert), ("tls.key", self.tls.key)]
        if self.usrpwd is not None:
            paths.append(("usrpwd.dictionary_file", self.usrpwd.dictionary_file))
            if self.usrpwd.password_file is not None:
                paths.append(("usrpwd.password_file", self.usrpwd.password_file))
        for name, p in paths:
            if not os.access(p, os.R_OK):
                raise SecurityError(f"{name}: {p} does not exist or is not readable")

    def zenoh_settings(self) -> dict[str, object]:
        """The Zenoh config entries (key path -> JSON value) this security mode needs; warns if insecure."""
        if self.mode == "insecure":
            warnings.warn("Zenoh link opened over plain TCP without authentication (security mode 'insecure'): "
                          "anyone on the network can read the streams and send samples to the slave",
                          InsecureLinkWarning, stacklevel=3)
            return {}
        self.check_files()
        out: dict[str, object] = {}
        if self.tls is not None:
            t = self.tls
            out.update({
                "transport/link/tls/root_ca_certificate": str(t.ca_cert),
                "transport/link/tls/listen_certificate": str(t.cert),
                "transport/link/tls/listen_private_key": str(t.key),
                "transport/link/tls/connect_certificate": str(t.cert),
                "transport/link/tls/connect_private_key": str(t.key),
                "transport/link/tls/enable_mtls": True,
                "transport/link/tls/verify_name_on_connect": t.verify_name,
            })
        if self.usrpwd is not None:
            u = self.usrpwd
            out.update({
                "transport/auth/usrpwd/user": u.user,
                "transport/auth/usrpwd/password": u.resolved_password(),
                "transport/auth/usrpwd/dictionary_file": str(u.dictionary_file),
            })
        return out


def access_control(tls: TlsFiles, key_prefix: str) -> dict | None:
    """Zenoh ``access_control`` binding the other station's certificate to its role, or None if not configured.

    Everything is denied except, for a peer presenting ``tls.peer_common_name``: publishing on its role's
    stream (``<prefix>/*/m2s`` for a master, ``/s2m`` for a slave) and subscribing to the other one; and our
    own publications and subscriptions under ``<prefix>/**`` towards it. So a slave's certificate cannot
    publish master samples to the slave station (nor any other certificate of the lab CA).
    """
    if tls.peer_common_name is None:
        return None
    pub, sub = ("m2s", "s2m") if tls.peer_role == "master" else ("s2m", "m2s")
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": [
            {"id": "peer-publishes-its-stream", "permission": "allow", "flows": ["ingress"], "messages": ["put"],
             "key_exprs": [f"{key_prefix}/*/{pub}"]},
            {"id": "peer-subscribes-our-stream", "permission": "allow", "flows": ["ingress"],
             "messages": ["declare_subscriber"], "key_exprs": [f"{key_prefix}/*/{sub}"]},
            {"id": "our-streams-to-peer", "permission": "allow", "flows": ["egress"],
             "messages": ["put", "declare_subscriber"], "key_exprs": [f"{key_prefix}/**"]},
        ],
        "subjects": [{"id": "peer-certificate", "cert_common_names": [tls.peer_common_name]}],
        "policies": [{"rules": ["peer-publishes-its-stream", "peer-subscribes-our-stream", "our-streams-to-peer"],
                      "subjects": ["peer-certificate"]}],
    }


def _resolve_relative(data: dict, base: Path) -> dict:
    """Make the file paths in a raw security table absolute, relative to ``base``."""
    data = dict(data)
    for section, keys in (("tls", ("ca_cert", "cert", "key")), ("usrpwd", ("password_file", "dictionary_file"))):
        if isinstance(data.get(section), dict):
            sec = dict(data[section])
            for k in keys:
                if isinstance(sec.get(k), str) and not Path(sec[k]).is_absolute():
                    sec[k] = str(base / sec[k])
            data[section] = sec
    return data


def security_from_table(table: dict, base_dir: str | os.PathLike = ".") -> SecurityConfig:
    """Validate a security table (from a profile or a file); relative paths are taken from ``base_dir``."""
    try:
        return SecurityConfig.model_validate(_resolve_relative(table, Path(base_dir)))
    except ValidationError as e:
        raise SecurityError(f"link security config: {e}") from e


def load_security(path: str | os.PathLike) -> SecurityConfig:
    """Read a security TOML file; relative paths inside are relative to the file's folder."""
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text())
    except OSError as e:
        raise SecurityError(f"link security file {p}: {e}") from e
    except tomllib.TOMLDecodeError as e:
        raise SecurityError(f"link security file {p}: not valid TOML ({e})") from e
    return security_from_table(data, p.parent)


# ---------------------------------------------------------------------------------------------------------
# certificates


def _write_private(path: Path, data: bytes) -> None:
    """Create ``path`` for the owner only (0600) and write ``data``; never opens an existing file or a symlink.

    ``O_EXCL`` refuses any file already at ``path`` (a planted file keeps its own mode and would leak the key),
    ``O_NOFOLLOW`` refuses a symlink. Callers write into a private (0700) temp dir and rename into place.
    """
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
    fd = os.open(path, flags, 0o600)
    try:
        os.fchmod(fd, 0o600)  # whatever the umask
        with os.fdopen(fd, "wb") as f:
            fd = -1
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
    finally:
        if fd >= 0:
            os.close(fd)


def _write_public(path: Path, data: bytes) -> None:
    """Create ``path`` (0644, exclusive, never through a symlink) and write ``data``."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
    with os.fdopen(os.open(path, flags, 0o644), "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


def _install(staged: Path, out: Path, names: list[str]) -> None:
    """Move every ``staged/<name>`` to ``out/<name>`` as one unit: on any failure the old files are restored.

    Each file is renamed atomically; files it replaces are first hard-linked (or copied) into
    ``staged/.old`` so a failure part-way puts every already-replaced file back and removes new ones, and
    the directory never keeps a CA and certificates of two different runs.
    """
    backup = staged / ".old"
    backup.mkdir(mode=0o700)
    had_old: dict[str, bool] = {}
    done: list[str] = []
    try:
        for n in names:
            dst = out / n
            had_old[n] = os.path.lexists(dst)
            if had_old[n]:
                try:
                    os.link(dst, backup / n, follow_symlinks=False)
                except OSError:
                    shutil.copy2(dst, backup / n, follow_symlinks=False)
            os.replace(staged / n, dst)
            done.append(n)
    except BaseException:
        for n in reversed(done):
            try:
                if had_old[n]:
                    os.replace(backup / n, out / n)
                else:
                    os.unlink(out / n)
            except OSError:  # best effort: report the original error
                pass
        raise


def _sign_station_cert(ca_key, ca_name, station: str, sans, not_before, not_after) -> tuple[bytes, bytes]:
    """A fresh P-256 key and a CA-signed TLS server+client certificate for ``station``: (cert PEM, key PEM)."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    key = ec.generate_private_key(ec.SECP256R1())
    cert = (x509.CertificateBuilder()
            .subject_name(x509.Name([x509.NameAttribute(NameOID.ORGANIZATION_NAME, "exoframe lab"),
                                     x509.NameAttribute(NameOID.COMMON_NAME, common_name(station))]))
            .issuer_name(ca_name).public_key(key.public_key()).serial_number(x509.random_serial_number())
            .not_valid_before(not_before).not_valid_after(not_after)
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(x509.SubjectAlternativeName(sans), critical=False)
            .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH,
                                                  ExtendedKeyUsageOID.CLIENT_AUTH]), critical=False)
            .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()),
                           critical=False)
            .sign(ca_key, hashes.SHA256()))
    pem = serialization.Encoding.PEM
    key_pem = key.private_bytes(pem, serialization.PrivateFormat.PKCS8, serialization.NoEncryption())
    return cert.public_bytes(pem), key_pem


#: the role each default station name is bound to, and the other station's
_PEER_OF = {"master": "slave", "slave": "master"}


def common_name(station: str) -> str:
    """The certificate common name ``make_certs`` gives ``station``."""
    return f"exoframe {station}"


def station_toml(station: str, stations: tuple[str, ...] = DEFAULT_STATIONS) -> str:
    """The ``<station>.toml`` security file ``make_certs`` writes (paths relative to its folder).

    For the stations ``master`` and ``slave`` issued together it also binds the other station's certificate
    to its role (``peer_common_name``, ``peer_role``: enforced by Zenoh access control).
    """
    text = (f'# exoframe link security for station "{station}" (run with --link-config {station}.toml)\n'
            f'mode = "mtls"\n\n[tls]\nca_cert = "ca.pem"\ncert = "{station}.pem"\nkey = "{station}.key"\n')
    peer = _PEER_OF.get(station)
    if peer is not None and peer in stations:
        text += (f'# only the {peer} certificate may reach this station, and only on the {peer} stream\n'
                 f'peer_common_name = "{common_name(peer)}"\npeer_role = "{peer}"\n')
    return text


def make_certs(directory: str | os.PathLike, stations: tuple[str, ...] = DEFAULT_STATIONS,
               hosts: tuple[str, ...] = (), days: int = 825, overwrite: bool = False) -> dict[str, Path]:
    """Create a lab CA and one certificate per station in ``directory``; also a ``<station>.toml`` security file.

    Each station certificate names ``localhost``, the loopback addresses and every entry of ``hosts`` (host
    names or IP addresses of the station machines), and is usable as both TLS server and client. Keys are
    ECDSA P-256, created 0600 with ``O_EXCL|O_NOFOLLOW``. Everything is generated into a private (0700) temp
    directory inside ``directory`` and then renamed into place as one unit: a failure (also of an
    ``overwrite``) leaves the previous set untouched, never a CA and certificates that do not match.
    Existing files are never overwritten unless ``overwrite``. Returns the written paths by name
    (``ca.pem``, ``ca.key``, ``master.pem``, ...).
    """
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import NameOID

    out = Path(directory)
    if not stations:
        raise SecurityError("make_certs: give at least one station name")
    for s in stations:
        if not s.replace("-", "").replace("_", "").isalnum():
            raise SecurityError(f"make_certs: station name {s!r} must be letters, digits, '-' or '_'")
    names = ["ca.pem", "ca.key"] + [f"{s}{ext}" for s in stations for ext in (".pem", ".key", ".toml")]
    out.mkdir(parents=True, exist_ok=True)
    existing = [n for n in names if os.path.lexists(out / n)]
    if existing and not overwrite:
        raise SecurityError(f"make_certs: {out} already holds {', '.join(existing)}; refusing to overwrite "
                            "(pass overwrite=True / --force to replace the lab's certificates)")

    now = _dt.datetime.now(_dt.timezone.utc)
    not_before = now - _dt.timedelta(minutes=5)
    not_after = now + _dt.timedelta(days=days)
    pem = serialization.Encoding.PEM
    pkcs8 = serialization.PrivateFormat.PKCS8
    nokey = serialization.NoEncryption()

    staged = Path(tempfile.mkdtemp(prefix=".make-certs-", dir=out))  # 0700, unpredictable name
    try:
        ca_key = ec.generate_private_key(ec.SECP256R1())
        ca_name = x509.Name([x509.NameAttribute(NameOID.ORGANIZATION_NAME, "exoframe lab"),
                             x509.NameAttribute(NameOID.COMMON_NAME, "exoframe lab CA")])
        ca_cert = (x509.CertificateBuilder().subject_name(ca_name).issuer_name(ca_name)
                   .public_key(ca_key.public_key()).serial_number(x509.random_serial_number())
                   .not_valid_before(not_before).not_valid_after(not_after)
                   .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
                   .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=True, crl_sign=True,
                                                content_commitment=False, key_encipherment=False,
                                                data_encipherment=False, key_agreement=False,
                                                encipher_only=False, decipher_only=False), critical=True)
                   .add_extension(x509.SubjectKeyIdentifier.from_public_key(ca_key.public_key()), critical=False)
                   .sign(ca_key, hashes.SHA256()))
        _write_public(staged / "ca.pem", ca_cert.public_bytes(pem))
        _write_private(staged / "ca.key", ca_key.private_bytes(pem, pkcs8, nokey))

        sans: list[x509.GeneralName] = []
        for h in dict.fromkeys(DEFAULT_HOSTS + tuple(hosts)):
            try:
                sans.append(x509.IPAddress(ipaddress.ip_address(h)))
            except ValueError:
                sans.append(x509.DNSName(h))
        for s in stations:
            cert_pem, key_pem = _sign_station_cert(ca_key, ca_name, s, sans, not_before, not_after)
            _write_public(staged / f"{s}.pem", cert_pem)
            _write_private(staged / f"{s}.key", key_pem)
            _write_public(staged / f"{s}.toml", station_toml(s, tuple(stations)).encode())
        _install(staged, out, names)
    finally:
        shutil.rmtree(staged, ignore_errors=True)
    return {n: out / n for n in names}
