"""A recording's episodes from its ``/episode`` markers (:mod:`exoframe.runtime.episodes`), and what is dropped.

An episode is the ticks from its ``start`` marker's time up to, not including, its ``end`` marker's. A
``discard`` marker drops the attempt under way, or the named earlier attempt (re-recorded from its reset); of the
attempts of one episode index the last one kept wins. An episode whose end is missing or lies past the last
readable tick (a recording cut off) is dropped, and said so. A recording without markers is one episode: all its
ticks, with the session's task (``--task``; ``teleoperation`` without one).
"""

from __future__ import annotations

from dataclasses import dataclass, field

DEFAULT_TASK = "teleoperation"


@dataclass
class EpisodeSpan:
    """One episode of a recording: ticks ``[first, stop)`` of its source, its task and metadata."""

    first: int
    stop: int
    task: str
    index_in_recording: int
    attempt: int
    metadata: dict = field(default_factory=dict)


def episode_spans(src) -> tuple[list[EpisodeSpan], list[str]]:
    """``(episodes, dropped)``: the source's whole episodes in order, and one line per dropped one."""
    t = src.t_ns
    n = src.ticks
    dropped: list[str] = []
    name = src.path.name
    if not src.markers:
        task = src.session.get("task") or DEFAULT_TASK
        if src.truncated:
            dropped.append(f"{name}: no episode markers; the readable part (ticks 0..{n}) is one episode, "
                           f"{src.truncated}")
        meta = {"profile": src.session.get("profile"),
                "device": (src.session.get("plugins", {}).get("master") or {}).get("name"),
                "plugins": {k: v.get("name") for k, v in src.session.get("plugins", {}).items()}}
        return ([EpisodeSpan(0, n, task, 0, 1, meta)] if n else []), dropped
    kept: dict[int, tuple] = {}  # episode index -> (attempt, start_ns, end_ns, task, meta)
    open_ep = None
    for t_ns, m in src.markers:
        ev = m.get("event")
        if ev == "start":
            open_ep = (int(m["episode_index"]), int(m["attempt"]), t_ns, m.get("task") or DEFAULT_TASK,
                       {k: m.get(k) for k in ("profile", "device", "plugins")})
        elif ev == "end" and open_ep is not None:
            idx, att, t0, task, meta = open_ep
            kept[idx] = (att, t0, t_ns, task, meta)
            open_ep = None
        elif ev == "discard":
            idx, att = int(m["episode_index"]), int(m["attempt"])
            if open_ep is not None and open_ep[1] == att:
                open_ep = None
            elif idx in kept and kept[idx][0] == att:
                del kept[idx]
    if open_ep is not None:
        dropped.append(f"{name}: episode {open_ep[0]} (attempt {open_ep[1]}) has no end marker: "
                       f"{src.truncated or 'the session ended during it'}")
    out = []
    last_ns = int(t[-1]) if n else -1
    for idx in sorted(kept):
        att, t0, t1, task, meta = kept[idx]
        first, stop = (int(x) for x in t.searchsorted([t0, t1]))
        if t1 > last_ns + 1 and stop >= n and src.truncated:  # the end lies past the readable ticks
            dropped.append(f"{name}: episode {idx} (attempt {att}) ends at t={t1 * 1e-9:.3f} s, past the last "
                           f"readable tick: {src.truncated}")
            continue
        if stop - first < 1:
            dropped.append(f"{name}: episode {idx} (attempt {att}) has no ticks")
            continue
        out.append(EpisodeSpan(first, stop, task, idx, att, meta))
    return out, dropped
