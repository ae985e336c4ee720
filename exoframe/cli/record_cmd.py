"""``exoframe record info FILE`` and ``exoframe record export FILE --csv OUT``: an MCAP recording read back."""

from __future__ import annotations

import json
from pathlib import Path


def add_parser(subparsers) -> None:
    """Register ``exoframe record`` and its actions (info, export) on ``subparsers``."""
    p = subparsers.add_parser("record", help="inspect and export MCAP recordings (DIR/run.mcap)")
    sub = p.add_subparsers(dest="record_cmd", metavar="ACTION")
    i = sub.add_parser("info", help="duration, channels, message counts, plugins, faults")
    i.add_argument("file", help="the recording (run.mcap)")
    i.add_argument("--json", action="store_true", help="print the info as JSON")
    i.set_defaults(func=cmd_info)
    e = sub.add_parser("export", help="export a recording (e.g. to trace.csv's columns)")
    e.add_argument("file", help="the recording (run.mcap)")
    e.add_argument("--csv", required=True, metavar="OUT", help="write the trace.csv columns to OUT")
    e.set_defaults(func=cmd_export)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def cmd_info(args) -> int:
    """Print a recording's duration, channels (schema, encoding, messages), plugins and faults."""
    from exoframe.recording.reader import Recording

    info = Recording(args.file).info()
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    print(f"{info['file']}: exoframe recording format {info['format_version']}, profile {info['profile']}")
    print(f"  duration {info['duration_s']:.3f} s, {info['ticks']} ticks at {info['rate_hz']:g} Hz "
          f"({info['clock']} clock)")
    print("  plugins: " + ", ".join(f"{k} {v}" for k, v in info["plugins"].items()))
    print("  channels:")
    for topic, c in info["channels"].items():
        print(f"    {topic:22s} {c['schema'] or '-':28s} {c['encoding']:9s} {c['messages']:8d} messages")
    print("  attachments: " + (", ".join(info["attachments"]) or "none"))
    faults = [f for f in info["faults"] if f["name"] != "session"]
    print(f"  faults: {len(faults)}")
    for f in faults[:20]:
        print(f"    t={f['t_s']:.3f} s {f['name']}: {f['message']}")
    return 0


def cmd_export(args) -> int:
    """Write the recording's rows with ``trace.csv``'s columns."""
    from exoframe.recording.reader import Recording

    out = Recording(args.file).export_csv(Path(args.csv))
    print(f"wrote {out}")
    return 0
