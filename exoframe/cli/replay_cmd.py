"""``exoframe replay FILE``: replay a recording's operator into a slave (the recorded one unless overridden).

The short form of ``exoframe run --master replay --master-config '{"file": FILE}'`` with the recording's own
profile (its ``profile.toml`` attachment), rate, clock, scene and plugins (with their configs); ``--slave``,
``--mapping`` and ``--feedback`` swap one (with that plugin's default config, or ``--*-config``).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path


def add_parser(subparsers) -> None:
    """Register ``exoframe replay`` on ``subparsers``."""
    p = subparsers.add_parser("replay", help="replay a recording's operator (run.mcap) into a slave")
    p.add_argument("file", help="the recording (run.mcap)")
    for k in ("slave", "mapping", "feedback"):
        p.add_argument(f"--{k}", help=f"{k} plugin (default: the recording's)")
        p.add_argument(f"--{k}-config", help=f"JSON object: the {k} plugin's config (default: the recording's "
                                              f"when the plugin is the recorded one, else the plugin's defaults)")
    p.add_argument("--scene", help="slave scene: a preset name or a JSON object (default: the recording's)")
    p.add_argument("--clock", choices=("sim", "real"), default=None, help="default: the recording's")
    p.add_argument("--out", default="runs/replay", help="output directory (default runs/replay)")
    p.add_argument("--no-record", action="store_true", help="do not write the replay's own run.mcap")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run_defaults() -> argparse.Namespace:
    """``exoframe run``'s arguments at their defaults, from its own parser: every option it reads is present
    (an option added to ``run`` later cannot be missing here)."""
    from exoframe.cli.run_cmd import add_parser as add_run_parser

    parser = argparse.ArgumentParser(prog="exoframe")
    add_run_parser(parser.add_subparsers(dest="command"))
    return parser.parse_args(["run"])


def run(args) -> int:
    """Check the recording, then run the session with the replay master."""
    from exoframe.cli.run_cmd import run as run_session
    from exoframe.recording.reader import Recording

    rec = Recording(args.file)  # a corrupt or newer-format file stops here, naming the file
    if rec.note is not None:  # a cut-off file: replayed up to its last whole record
        print(f"warning: {rec.note}", file=sys.stderr, flush=True)
    from exoframe.recording.model_check import check_model_joints

    check_model_joints(rec)  # a recording of another model's joints: one line naming the joint and the file
    sess = rec.session
    plugins = sess.get("plugins", {})
    if "master" not in plugins:
        raise ValueError(f"{rec.path}: the recording has no master station: nothing to replay")
    rate = float(sess["rate_hz"])
    ticks = rec.info()["ticks"]
    ns = run_defaults()
    ns.__dict__.update(
        master="replay", master_config=json.dumps({"file": str(rec.readable_path)}),
        duration=max(1, ticks) / rate, rate=rate, clock=args.clock or sess.get("clock", "sim"), out=args.out,
        link_delay_ticks=int(sess.get("link_delay_ticks", 0)), quiet=args.quiet, no_record=args.no_record)
    for k in ("slave", "mapping", "feedback"):
        chosen = getattr(args, k)
        recorded = plugins.get(k, {})
        setattr(ns, k, chosen or recorded.get("name"))
        cfg = getattr(args, f"{k}_config")
        if cfg is None and (chosen is None or chosen == recorded.get("name")):
            cfg = json.dumps(recorded.get("config", {}))
        setattr(ns, f"{k}_config", cfg)
    scene = args.scene if args.scene is not None else sess.get("scene")
    ns.scene = scene if isinstance(scene, str) or scene is None else json.dumps(scene)
    with tempfile.TemporaryDirectory() as tmp:
        profile = Path(tmp) / "recorded_profile.toml"
        profile.write_bytes(rec.attachment("profile.toml"))
        ns.profile = str(profile)
        print(f"replaying {rec.path} ({ticks} ticks, {ticks / rate:g} s at {rate:g} Hz) into {ns.slave}", flush=True)
        return run_session(ns)
