"""``exoframe aimech``'s argument parser alone: the tools' modules (numpy, python-can, the drivers) load only
when a tool runs, so ``exoframe --help`` and the other commands do not pay for them."""

from __future__ import annotations


def run_tool(args) -> int:
    """Run the chosen tool (:func:`exoframe_aimech.cli.run_tool`), importing it now."""
    from exoframe_aimech.cli import run_tool as run

    return run(args)


def add_parser(subparsers) -> None:
    """Add ``aimech`` and its tools to an argparse subparsers object."""
    p = subparsers.add_parser("aimech", help="AIMech motor bring-up: scan, info, enable, disable, zero, monitor, "
                                             "set-id, load")
    tools = p.add_subparsers(dest="tool", metavar="TOOL", required=True)

    def tool(name, help_text):
        t = tools.add_parser(name, help=help_text)
        t.add_argument("--profile", help="profile whose aimech master config to use (default: built-in defaults)")
        t.add_argument("--simulate", action="store_true", help="run against the in-process motor simulator "
                                                                "(the config's buses must be 'virtual')")
        t.set_defaults(func=run_tool)
        return t

    tool("scan", "which ids answer on which bus: protocol, joint, firmware, state")
    tool("info", "one motor's registers / parameters and position").add_argument("joint")
    t = tool("enable", "enable one motor at zero torque for a few seconds, then disable it")
    t.add_argument("joint")
    t.add_argument("--seconds", type=float, default=2.0)
    t.add_argument("--clear", action="store_true", help="clear a latched fault first")
    t = tool("disable", "disable one motor (or 'all')")
    t.add_argument("joint")
    t.add_argument("--force", action="store_true", help="disable even a loaded joint (support the arm!)")
    tool("zero", "make the motor's current position its zero (motor disabled and still)").add_argument("joint")
    t = tool("monitor", "live table: positions, velocities, torques, temperatures, errors")
    t.add_argument("--hz", type=float, default=4.0)
    t.add_argument("--seconds", type=float, default=10.0)
    t = tool("set-id", "give a motor a new CAN id (DAMIAO: MST_ID = id + 0x10, saved to flash)")
    t.add_argument("joint")
    t.add_argument("new_id", type=int)
    tool("load", "bus load of the configuration at 500 Hz and 1 kHz, one or two buses")
