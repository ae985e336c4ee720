"""``exoframe record info FILE``, ``exoframe record export FILE --csv OUT``, ``exoframe record export FILES...
--lerobot DIR`` and ``exoframe record recover FILE [-o OUT]``: MCAP recordings read back, as a trace or as a
LeRobot dataset (a cut-off one up to its last whole record, saying what was cut)."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path


def add_parser(subparsers) -> None:
    """Register ``exoframe record`` and its actions (info, export) on ``subparsers``."""
    p = subparsers.add_parser("record", help="inspect and export MCAP recordings (DIR/run.mcap)")
    sub = p.add_subparsers(dest="record_cmd", metavar="ACTION")
    i = sub.add_parser("info", help="duration, channels, message counts, plugins, faults")
    i.add_argument("file", help="the recording (run.mcap)")
    i.add_argument("--json", action="store_true", help="print the info as JSON")
    i.set_defaults(func=cmd_info)
    e = sub.add_parser("export", help="export recordings: one to trace.csv's columns, or any set as a LeRobot "
                                      "dataset (docs/datasets.md)")
    e.add_argument("files", nargs="+", metavar="FILE", help="the recordings (run.mcap)")
    to = e.add_mutually_exclusive_group(required=True)
    to.add_argument("--csv", metavar="OUT", help="write the trace.csv columns of one recording to OUT")
    to.add_argument("--lerobot", metavar="DIR", help="write a LeRobotDataset (v3.0) into the new directory DIR")
    e.add_argument("--fps", type=float, default=50.0, help="--lerobot: frames per second (default 50)")
    e.add_argument("--action", choices=("joints", "pose"), default="joints",
                   help="--lerobot: the action: the slave's commanded joints (default) or the scaled target pose")
    e.add_argument("--robot-type", default=None, help="--lerobot: info.json's robot_type (default: the slave plugin)")
    e.add_argument("--force", action="store_true", help="--lerobot: replace DIR if it holds a LeRobot dataset")
    e.set_defaults(func=cmd_export)
    r = sub.add_parser("recover", help="write a cut-off recording's readable part as a clean MCAP file")
    r.add_argument("file", help="the recording (run.mcap), e.g. left by a killed run")
    r.add_argument("-o", "--out", metavar="OUT", help="the clean copy to write (default FILE.recovered.mcap)")
    r.set_defaults(func=cmd_recover)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def cmd_info(args) -> int:
    """Print a recording's duration, channels (schema, encoding, messages), plugins and faults."""
    from exoframe.recording.reader import Recording

    rec = Recording(args.file)
    info = rec.info()
    _say_cut(rec)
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
    """Write one recording's rows with ``trace.csv``'s columns, or the recordings as a LeRobot dataset."""
    if args.lerobot is not None:
        return _export_lerobot(args)
    from exoframe.recording.reader import Recording

    if len(args.files) != 1:
        raise ValueError(f"--csv writes one recording; got {len(args.files)} (--lerobot takes several)")
    rec = Recording(args.files[0])
    _say_cut(rec)
    out = rec.export_csv(Path(args.csv))
    print(f"wrote {out}")
    return 0


def _say_cut(rec) -> None:
    if rec.note is not None:
        print(f"warning: {rec.note}", file=sys.stderr, flush=True)


def cmd_recover(args) -> int:
    """Write the readable part of ``args.file`` (all of a whole one) to ``args.out`` as a complete MCAP file."""
    from exoframe.recording.reader import Recording, RecordingError
    from exoframe.recording.recover import recover

    src = Path(args.file)
    out = Path(args.out) if args.out else src.with_name(src.stem + ".recovered.mcap")
    if out.exists() and out.resolve() == src.resolve():
        raise RecordingError(f"{out}: the clean copy must not overwrite the recording it is read from")
    if not src.is_file():
        raise RecordingError(f"{src}: no such recording")
    from exoframe.recording.reader import MAGIC

    with open(src, "rb") as f:
        if f.read(len(MAGIC)) != MAGIC:
            raise RecordingError(f"{src}: not an MCAP file (bad magic); nothing written")
    tmp = out.with_name(out.name + ".partial")
    try:
        scan = recover(src, tmp)
        try:
            Recording(tmp)  # the copy opens as a whole exoframe recording, or nothing is left behind
        except RecordingError as err:
            why = str(err).split(": ", 1)[-1]
            raise RecordingError(f"{src}: its readable part is not an exoframe recording ({why}); nothing "
                                 "written") from err
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
    what = "whole recording copied" if scan.complete else scan.describe()
    print(f"wrote {out}: {len(scan.messages)} messages; {what}")
    return 0


def _export_lerobot(args) -> int:
    import sys

    from exoframe.datasets.lerobot import export_lerobot

    r = export_lerobot(args.files, args.lerobot, fps=args.fps, action=args.action, robot_type=args.robot_type,
                       force=args.force)
    print(f"wrote LeRobot dataset {r.root}: {r.episodes} episodes, {r.frames} frames at {args.fps:g} fps, "
          f"{len(r.tasks)} task{'s' if len(r.tasks) != 1 else ''} ({'; '.join(r.tasks)}); {r.recorded_s:.1f} s "
          f"recorded exported in {r.export_s:.2f} s ({r.speed:.0f}x real time)")
    for d in r.dropped:
        print(f"dropped: {d}", file=sys.stderr)
    return 0
