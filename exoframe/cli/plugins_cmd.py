"""``exoframe plugins``: installed plugins of every kind, from metadata (``--check`` also imports them)."""

from __future__ import annotations

import json


def add_parser(subparsers) -> None:
    """Add ``exoframe plugins``."""
    p = subparsers.add_parser("plugins", help="list installed plugins (masters, slaves, mappings, feedback)")
    p.add_argument("--json", action="store_true", help="print JSON {kind: [{name, distribution, version}]}")
    p.add_argument("--check", action="store_true", help="also import each plugin and report load errors")
    p.set_defaults(func=run)


def run(args) -> int:
    """List the installed plugins of each kind (``--check``: import each); exit code."""
    from exoframe.registry import check_loadable, list_all

    table = list_all()
    errors = {k: check_loadable(k) for k in table} if args.check else {}
    if args.json:
        out = {}
        for kind, infos in table.items():
            out[kind] = []
            for i in infos:
                d = i.as_dict()
                if args.check:
                    d["load_error"] = errors[kind].get(i.name)
                out[kind].append(d)
        print(json.dumps(out, indent=2))
        return 0
    rows = [("KIND", "NAME", "DISTRIBUTION", "VERSION", "OBJECT" if not args.check else "STATUS")]
    for kind, infos in table.items():
        for i in infos:
            last = i.value if not args.check else (errors[kind].get(i.name) or "ok")
            rows.append((kind, i.name, i.distribution, i.version, last))
    widths = [max(len(r[c]) for r in rows) for c in range(4)]
    for r in rows:
        print("  ".join(r[c].ljust(widths[c]) for c in range(4)) + "  " + r[4])
    return 1 if any(v for e in errors.values() for v in e.values()) else 0
