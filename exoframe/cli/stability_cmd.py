"""``exoframe experiment stability`` and the contact-law options ``experiment contact`` shares with it."""

from __future__ import annotations

import sys
from pathlib import Path


def _on_off(text: str) -> bool:
    t = text.strip().lower()
    if t not in ("on", "off"):
        import argparse

        raise argparse.ArgumentTypeError(f"{text!r}: allowed: on, off")
    return t == "on"


def add_contact_law_arguments(p, single: bool = True) -> None:
    """``--contact-law``, ``--table-stiffness``, ``--link-delay-ticks``, ``--lambda-f``, ``--passivity on|off``
    (``single``: one value each, as ``experiment contact`` takes them)."""
    from exoframe.experiments.stability import CONTACT_LAWS

    p.add_argument("--contact-law", choices=CONTACT_LAWS, default="hunt-crossley",
                   help="the table's contact law: hunt-crossley (nearly inelastic, the default) or elastic "
                        "(Kelvin-Voigt, no alpha)")
    p.add_argument("--table-stiffness", type=float, default=None, help="the table's contact stiffness, N/m "
                                                                       "(default 3e4)")
    p.add_argument("--link-delay-ticks", type=int, default=0, help="one-way in-process link delay, ticks")
    p.add_argument("--lambda-f", type=float, default=None, help="force scale lambda_f (default: the profile's)")
    p.add_argument("--passivity", type=_on_off, default=None, metavar="on|off",
                   help="the time-domain passivity layer (default: the profile's [safety.passivity], on)")


def contact_law_kwargs(args) -> dict:
    """The :func:`~exoframe.experiments.contact.run_contact` keywords of :func:`add_contact_law_arguments`;
    a bad value exits naming the flag and what is allowed."""
    import math

    from exoframe.cli.run_cmd import check_link_delay_ticks
    from exoframe.exceptions import ConfigError

    k = args.table_stiffness
    if k is not None and not (math.isfinite(k) and 0 < k <= 1e8):
        raise SystemExit(f"--table-stiffness {k}: allowed: a finite stiffness in (0, 1e8] N/m")
    if args.lambda_f is not None and not (math.isfinite(args.lambda_f) and 0 <= args.lambda_f <= 10):
        raise SystemExit(f"--lambda-f {args.lambda_f}: allowed: 0 to 10 (the profile's bounds on teleop.lambda_f)")
    try:
        check_link_delay_ticks(args.link_delay_ticks)
    except ConfigError as err:
        raise SystemExit(str(err)) from None
    return {"contact_law": args.contact_law, "table_stiffness_n_m": k, "link_delay_ticks": args.link_delay_ticks,
            "lambda_f": args.lambda_f, "passivity": args.passivity}


def stability_arguments(p) -> None:
    """``exoframe experiment stability [--profile P] [--slave NAME] [--strategies ...] [--laws ...]
    [--stiffness ...] [--delays ...] [--passivity on off] [--duration S] [--workers N] [--json] [--out DIR]``."""
    from exoframe.experiments import stability as S

    p.add_argument("--profile", default="profiles/demo.toml", help="profile name or path (default the demo's)")
    p.add_argument("--profiles-dir", default=None, help="directory of named profiles")
    p.add_argument("--slave", default=S.DEFAULT_SLAVE, help=f"slave plugin (default {S.DEFAULT_SLAVE})")
    p.add_argument("--strategies", nargs="+", choices=S.STRATEGIES, default=list(S.STRATEGIES))
    p.add_argument("--laws", nargs="+", choices=S.CONTACT_LAWS, default=list(S.CONTACT_LAWS))
    p.add_argument("--stiffness", nargs="+", type=float, default=list(S.STIFFNESSES_N_M), help="N/m")
    p.add_argument("--delays", nargs="+", type=int, default=list(S.DELAYS_TICKS), help="one-way link delay, ticks")
    p.add_argument("--passivity", nargs="+", type=_on_off, default=[False, True], metavar="on|off")
    p.add_argument("--duration", type=float, default=S.CASE_DURATION_S, help="session length per case, s")
    p.add_argument("--rate", type=float, default=500.0, help="tick rate, Hz")
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: one per CPU)")
    p.add_argument("--json", action="store_true", help='print {"cases": [...], "params": {...}}')
    p.add_argument("--out", default=None, help="directory for stability.json and stability.png "
                                               "(default runs/stability)")
    p.set_defaults(func=stability)


def stability(args) -> int:
    """Run the grid; print the table (or ``--json``), write ``stability.json`` and ``stability.png``."""
    from exoframe.experiments import stability as S
    from exoframe.profile import load_profile
    from exoframe.runtime.outputs import dumps_json, write_json_atomic

    load_profile(args.profile, args.profiles_dir)  # a bad profile fails here, before any worker starts
    if not args.duration > 0:
        raise SystemExit(f"--duration must be > 0 s, got {args.duration}")
    for k in args.stiffness:
        if not 0 < k <= 1e8:
            raise SystemExit(f"--stiffness {k}: allowed: (0, 1e8] N/m")
    for d in args.delays:
        if not 0 <= d <= 500:
            raise SystemExit(f"--delays {d}: allowed: 0 to 500 ticks")
    if args.workers is not None and args.workers < 1:
        raise SystemExit(f"--workers {args.workers}: allowed: 1 or more")
    cases = S.grid(args.strategies, args.laws, args.stiffness, args.delays, args.passivity)
    doc = S.run_stability((args.profile, args.profiles_dir), cases, args.slave, args.duration, args.rate,
                          args.workers)
    out = Path(args.out or "runs/stability")
    out.mkdir(parents=True, exist_ok=True)
    S.plot(doc, out)
    pub = S.public(doc)
    write_json_atomic(out / "stability.json", pub)
    if args.json:
        print(dumps_json(pub), end="")
    else:
        print(S.format_table(pub))
        print(f"wrote {out / 'stability.json'}" + (f" and {out / 'stability.png'}" if (out / 'stability.png').exists()
                                                     else ""), file=sys.stdout)
    return 0
