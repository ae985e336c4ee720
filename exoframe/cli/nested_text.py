"""A benchmark's nested result (dicts, lists, numbers) as indented ``key: value`` lines for a terminal, in
place of a one-line JSON dump: one key per line, numbers rounded to 4 significant digits, short lists of
numbers on one line."""

from __future__ import annotations

import math


def _num(x) -> str:
    if isinstance(x, bool) or x is None:
        return {True: "yes", False: "no", None: "-"}[x]
    if isinstance(x, int):
        return str(x)
    if isinstance(x, float):
        return "nan" if math.isnan(x) else f"{x:.4g}"
    return str(x)


def nested_lines(d, indent: int = 2) -> list[str]:
    """``d`` as lines ``key: value``, nested dicts indented by two more spaces."""
    pad = " " * indent
    lines = []
    if not isinstance(d, dict):
        return [pad + _num(d)]
    for k, v in d.items():
        if isinstance(v, dict):
            lines.append(f"{pad}{k}:")
            lines.extend(nested_lines(v, indent + 2))
        elif isinstance(v, (list, tuple)) and all(not isinstance(x, (dict, list, tuple)) for x in v) and len(v) <= 12:
            lines.append(f"{pad}{k}: [{', '.join(_num(x) for x in v)}]")
        elif isinstance(v, (list, tuple)):
            lines.append(f"{pad}{k}: ({len(v)} items)")
            for i, x in enumerate(v[:12]):
                lines.extend(nested_lines({f"[{i}]": x}, indent + 2))
        else:
            lines.append(f"{pad}{k}: {_num(v)}")
    return lines
