"""``exoframe link``: set up and check the networked link (certificates, security files, loopback benchmark)."""

from __future__ import annotations

import json
import sys


def add_parser(subparsers) -> None:
    """Add ``exoframe link make-certs | check | bench``."""
    p = subparsers.add_parser("link", help="networked link: make certificates, check a security file, benchmark")
    sub = p.add_subparsers(dest="link_command", metavar="LINK_COMMAND")
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])

    mk = sub.add_parser("make-certs", help="create a lab CA and per-station TLS certificates + security files")
    mk.add_argument("dir", help="output directory (created; existing certificates are never overwritten)")
    mk.add_argument("--station", action="append", default=None,
                    help="station name to issue a certificate for (repeatable; default: master and slave)")
    mk.add_argument("--host", action="append", default=[],
                    help="host name or IP address the station machines are reached at (repeatable); "
                         "localhost and loopback are always included")
    mk.add_argument("--days", type=int, default=825, help="validity, days (default 825)")
    mk.add_argument("--force", action="store_true", help="replace existing certificates in DIR")
    mk.set_defaults(func=_make_certs)

    ck = sub.add_parser("check", help="validate a link security file and show the Zenoh settings it yields")
    ck.add_argument("file", help="security TOML (e.g. DIR/slave.toml from make-certs)")
    ck.set_defaults(func=_check)

    bn = sub.add_parser("bench", help="loss and one-way latency at 1 kHz and 500 Hz on loopback vs raw UDP")
    bn.add_argument("--n", type=int, default=3000, help="records per rate and transport (default 3000)")
    bn.add_argument("--receiver", choices=("block", "spin"), default="block",
                    help="receiver blocks in the transport (default) or spins on poll")
    bn.add_argument("--json", action="store_true", help="print the full result as JSON")
    bn.set_defaults(func=_bench)


def _make_certs(args) -> int:
    from exoframe.link.security import DEFAULT_STATIONS, make_certs

    if args.days < 1:
        raise ValueError(f"--days must be >= 1, got {args.days}")
    stations = tuple(args.station) if args.station else DEFAULT_STATIONS
    written = make_certs(args.dir, stations=stations, hosts=tuple(args.host), days=args.days, overwrite=args.force)
    for name, path in written.items():
        print(f"  {path}")
    print(f"lab CA and certificates for {', '.join(stations)} written to {args.dir}\n"
          f"copy ca.pem, <station>.pem, <station>.key and <station>.toml to each station; keep ca.key offline.\n"
          f"run each station with --link-config <station>.toml and tls endpoints, e.g.\n"
          f"  exoframe run --role slave  --link zenoh --listen  0.0.0.0:7447 --link-config slave.toml ...\n"
          f"  exoframe run --role master --link zenoh --connect robot-pc:7447 --link-config master.toml ...")
    return 0


def _check(args) -> int:
    import warnings

    from exoframe.link.security import load_security

    sec = load_security(args.file)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        settings = sec.zenoh_settings()
    for w in caught:
        print(f"warning: {w.message}", file=sys.stderr)
    shown = {k: ("***" if k.endswith("password") else v) for k, v in settings.items()}
    print(f"security mode {sec.mode} ({sec.protocol} endpoints); files readable")
    for k, v in shown.items():
        print(f"  {k} = {json.dumps(v)}")
    if sec.tls is not None and sec.tls.peer_common_name is not None:
        print(f"access control: only the certificate {sec.tls.peer_common_name!r} may reach this station, "
              f"publishing the {sec.tls.peer_role} stream")
    return 0


def _bench(args) -> int:
    from exoframe.bench.link import bench_link

    res = bench_link(args.n, args.receiver)
    if args.json:
        print(json.dumps(res, indent=2))
        return 0
    for rate in ("1000hz", "500hz"):
        r = res[rate]
        z, u = r["zenoh"], r["udp"]
        print(f"{rate:>7}: zenoh one-way p50 {z['p50_us']:.0f} us p99 {z['p99_us']:.0f} us max {z['max_us']:.0f} us, "
              f"lost {z['lost']}/{z['sent']} | raw UDP p50 {u['p50_us']:.0f} us p99 {u['p99_us']:.0f} us, lost "
              f"{u['lost']} | zenoh/UDP latency ratio p50 {r['ratio_p50']:.2f} p99 {r['ratio_p99']:.2f} | "
              f"target (0 loss, p99 <= 1 ms) {'met' if r['meets_target'] else 'NOT met'}")
    return 0
