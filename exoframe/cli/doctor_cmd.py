"""``exoframe doctor [--json]``: how ready this machine is for a paced loop (:mod:`exoframe.doctor`)."""

from __future__ import annotations

import json


def add_parser(subparsers) -> None:
    """Register ``exoframe doctor``."""
    p = subparsers.add_parser("doctor", help="check this machine for real-time runs: kernel, limits, CAN, a paced "
                                             "loop; each line a verdict with its fix")
    p.add_argument("--json", action="store_true", help='print {"checks": [{"name", "verdict", "detail", "fix"}]}')
    p.add_argument("--paced-s", type=float, default=2.0,
                   help="the empty 1 kHz paced loop's length, s (default 2; allowed: 0.01 to 60)")
    p.set_defaults(func=run)


def run(args) -> int:
    """Run every check and print them; the exit code is 0 whatever the verdicts (they are the output)."""
    from exoframe.doctor import as_json, run_checks

    if not (0.01 <= args.paced_s <= 60):
        raise ValueError(f"--paced-s must be in [0.01, 60] s, got {args.paced_s:g}")
    checks = run_checks(args.paced_s)
    if args.json:
        print(json.dumps(as_json(checks), indent=2))
        return 0
    width = max(len(c.name) for c in checks)
    for c in checks:
        print(f"[{c.verdict:>4}] {c.name:<{width}}  {c.detail}")
        if c.fix:
            print(f"       {'':<{width}}  fix: {c.fix}")
    return 0
