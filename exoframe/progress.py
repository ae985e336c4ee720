"""Progress of a long command's steps (an experiment's configurations, a benchmark's parts), shown as a tqdm
bar on a terminal's stderr and nowhere else.

The code that loops calls :func:`over` (or :func:`step`); without a bar switched on by the CLI
(:func:`shown`) both are plain iteration / no-ops, so library callers and tests see nothing and pay nothing.
The CLI switches it on for ``exoframe experiment ...`` and ``exoframe bench`` when stderr is a terminal and
``--json`` is not given (stdout then carries the JSON document alone).

Why tqdm: a single dependency with no import-time cost worth speaking of (~20 ms), a bar that works on any
terminal and turns itself off on a pipe; rich's live display would take over the terminal's rendering
(and rich is viser's, silenced in the view's processes).
"""

from __future__ import annotations

import contextlib
import sys
from typing import Callable, Iterable, Iterator, TypeVar

T = TypeVar("T")

_enabled = False
_bar = None
_running = False  # a step of the begin()/step() bar is under way
_desc = ""


@contextlib.contextmanager
def shown(enabled: bool):
    """Within the block, :func:`over` and :func:`step` draw a bar when ``enabled`` (the CLI's decision)."""
    global _enabled
    was = _enabled
    _enabled = bool(enabled)
    try:
        yield
    finally:
        _enabled = was
        close()


def wanted(json_output: bool, stream=None) -> bool:
    """A bar is wanted: not ``--json`` and the stream (default stderr) is a terminal."""
    stream = stream or sys.stderr
    return not json_output and bool(getattr(stream, "isatty", lambda: False)())


def _new_bar(desc: str, total: int | None):
    import shutil

    from tqdm import tqdm

    # the terminal's size; one that reports none (a fresh pseudo-terminal: 0 x 0, where tqdm would hide the
    # bar as below the last row) counts as 100 x 24
    size = shutil.get_terminal_size((100, 24))
    return tqdm(total=total, desc=desc, unit="step", file=sys.stderr, leave=False, ncols=size.columns,
                nrows=size.lines,
                bar_format="{desc} {n_fmt}/{total_fmt} |{bar}| {elapsed} elapsed, ~{remaining} left")


def over(items: Iterable[T], desc: str, label: Callable[[T], str] = str, total: int | None = None) -> Iterator[T]:
    """``items``, one step of a bar ``desc`` each (its label shown while it runs) when a bar is shown."""
    global _bar
    if not _enabled:
        yield from items
        return
    items = list(items)
    close()
    _bar = _new_bar(desc, total if total is not None else len(items))
    try:
        for item in items:
            _bar.set_description_str(f"{desc}: {label(item)}", refresh=True)
            yield item
            _bar.update(1)
            _bar.refresh()  # every step shown (they are few; tqdm would skip those within its 0.1 s)
    finally:
        close()


def begin(desc: str, total: int) -> None:
    """Start a bar of ``total`` steps (then :func:`step` per step, :func:`close` at the end)."""
    global _bar, _running, _desc
    close()
    _running, _desc = False, desc
    if _enabled:
        _bar = _new_bar(desc, total)


def step(label: str) -> None:
    """The previous step (if any) is finished; ``label`` is the one running now (a bar from :func:`begin`)."""
    global _running
    if _bar is not None:
        if _running:
            _bar.update(1)
            _bar.refresh()
        _running = True
        _bar.set_description_str(f"{_desc}: {label}", refresh=True)


def close() -> None:
    """End the current bar (its line is erased: the result follows)."""
    global _bar, _running
    if _bar is not None:
        if _running:  # the last step of a begin()/step() bar is done
            _bar.update(1)
            _bar.refresh()
        _bar.close()
        _bar = None
    _running = False
