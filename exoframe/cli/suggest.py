"""Argument parsing that suggests the closest option or command for a misspelled one.

Python 3.11's argparse has no ``suggest_on_error`` (3.14 adds it); :class:`SuggestingParser` adds the same
help: an unrecognised ``--durration`` gets "did you mean --duration?" from the options of the (sub)command
that received it, and an invalid choice ("rn") the closest allowed one ("run"), by :func:`difflib.get_close_matches`.
Every subparser made from it (``add_subparsers`` uses the parent's class) suggests too.
"""

from __future__ import annotations

import argparse
import difflib
import re

_INVALID_CHOICE = re.compile(r"invalid choice: '([^']*)' \(choose from (.*)\)")


def close_matches(word: str, candidates, n: int = 3) -> list[str]:
    """The candidates closest to ``word`` (difflib's ratio >= 0.6), best first."""
    return difflib.get_close_matches(word, list(candidates), n=n, cutoff=0.6)


class SuggestingParser(argparse.ArgumentParser):
    """An :class:`argparse.ArgumentParser` whose errors suggest the closest option or choice."""

    def parse_known_args(self, args=None, namespace=None):
        """As argparse's, remembering on the namespace the innermost parser that left arguments over."""
        ns, extras = super().parse_known_args(args, namespace)
        if extras and getattr(ns, "_suggest_parser", None) is None:  # the innermost parser that saw them
            setattr(ns, "_suggest_parser", self)
        return ns, extras

    def parse_args(self, args=None, namespace=None):
        """As argparse's; an unrecognised option is reported with the closest options of its own command."""
        ns, extras = self.parse_known_args(args, namespace)
        owner = getattr(ns, "_suggest_parser", None) or self
        if hasattr(ns, "_suggest_parser"):
            delattr(ns, "_suggest_parser")
        if extras:
            hints = []
            for word in extras:
                if word.startswith("-") and len(word) > 1:
                    best = close_matches(word.split("=", 1)[0], owner._option_string_actions)
                    if best:
                        hints.append(f"{word}: did you mean {' or '.join(best)}?")
            msg = f"unrecognized arguments: {' '.join(extras)}" + ("".join(f"\n  {h}" for h in hints))
            owner.error(msg)
        return ns

    def error(self, message: str):
        """As argparse's (usage, message, exit 2), an invalid choice followed by the closest allowed one."""
        m = _INVALID_CHOICE.search(message)
        if m and "did you mean" not in message:
            choices = [c.strip().strip("'") for c in m.group(2).split(",")]
            best = close_matches(m.group(1), choices)
            if best:
                message += f"\n  did you mean {' or '.join(repr(b) for b in best)}?"
        super().error(message)
