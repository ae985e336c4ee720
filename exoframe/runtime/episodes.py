"""Episodes and tasks in one session: LeRobot's record loop on an exoframe run.

``exoframe run --task "wipe the table" --episodes N --episode-s T --reset-s R`` records N episodes of at most T s
each, with R s of reset between them, in one session and one MCAP (``DIR/run.mcap``). During an episode the
operator teleoperates; when it ends the master disengages, so the slave holds its last commanded posture while the
operator and the scene are reset (the clutch: on the next engage the mapping re-latches and the slave resumes from
where it held). Keys (and :meth:`EpisodeLoop.end_early` / :meth:`~EpisodeLoop.rerecord` /
:meth:`~EpisodeLoop.stop` for any other caller) follow LeRobot's: right arrow or ``n`` ends the episode (or the
reset) now; left arrow or ``r`` re-records it (during an episode: that attempt is discarded; during a reset: the
episode just ended is); Esc or ``q`` stops (the episode under way is kept, cut short, as LeRobot's loop does).

Every change is a marker on ``/episode`` (a ``foxglove.Log`` whose message is a JSON object, at the tick's time):
``start`` (``episode_index``, ``attempt``, ``task``, and the episode's metadata: the operator's profile, the
master device and every plugin), ``end`` (``reason``: ``time``, ``key``, ``stop``, ``session_end``) and
``discard`` (a re-recorded attempt). An episode is the ticks from its ``start`` marker's time up to, not
including, its ``end`` marker's; the exporter (:mod:`exoframe.datasets.lerobot`) keeps the last attempt of each
index that was not discarded. One MCAP with markers, not one file per episode: the session is one clock, one
writer process and one set of attachments; the resets stay in the log (what the operator did between episodes,
faults during a reset); a re-recorded attempt is marked, never deleted by a key press; and a file per episode
would restart the writer process (~1 s of imports) inside the reset.

The loop runs in :meth:`~exoframe.runtime.session.Session.run`'s ``before_tick``: per tick, a comparison of the
tick's time with the phase's end and a flag read (the keys' thread only sets flags).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

from exoframe.exceptions import ConfigError

#: the longest episode or reset ``--episode-s`` / ``--reset-s`` accept, s (1 h)
MAX_PHASE_S = 3600.0
#: the most episodes ``--episodes`` accepts
MAX_EPISODES = 10_000
#: re-recorded attempts the session's length leaves room for, per episode (the session is sized once)
RERECORD_ROOM = 1.0


@dataclass(frozen=True)
class EpisodePlan:
    """N episodes of ``episode_s`` with ``reset_s`` between them, all labelled ``task``."""

    episodes: int
    episode_s: float
    reset_s: float
    task: str

    def session_s(self, rate_hz: float) -> float:
        """The session's length, s: every episode and reset, with room for :data:`RERECORD_ROOM` re-recorded
        attempts per episode, plus a tick (the session ends earlier once the last episode is kept)."""
        n = self.episodes * (1.0 + RERECORD_ROOM)
        return n * self.episode_s + max(0.0, n - 1) * self.reset_s + 1.0 / rate_hz

    def to_json(self) -> dict:
        """The plan as the session description records it."""
        return {"episodes": self.episodes, "episode_s": self.episode_s, "reset_s": self.reset_s, "task": self.task}


def check_plan(episodes: int, episode_s: float, reset_s: float, task: str | None, rate_hz: float) -> EpisodePlan:
    """``--episodes/--episode-s/--reset-s/--task`` checked (a clear error naming the flag otherwise)."""
    if not 1 <= episodes <= MAX_EPISODES:
        raise ConfigError(f"--episodes must be a whole number in 1..{MAX_EPISODES}, got {episodes}")
    for flag, v, lo in (("--episode-s", episode_s, 1.0 / rate_hz), ("--reset-s", reset_s, 0.0)):
        if not (math.isfinite(v) and lo <= v <= MAX_PHASE_S):
            raise ConfigError(f"{flag} must be a number of seconds in {lo:g}..{MAX_PHASE_S:g} "
                              f"({'at least one tick' if lo else '0: no reset'}), got {v:g}")
    if task is not None and not task.strip():
        raise ConfigError("--task must be a non-empty description of the task, e.g. --task \"wipe the table\"")
    return EpisodePlan(int(episodes), float(episode_s), float(reset_s), (task or "teleoperation").strip())


class EpisodeLoop:
    """The record loop of one session (see the module's docstring).

    Args:
        plan: the episodes to record.
        metadata: each episode's metadata (profile, device, plugins), copied into every ``start`` marker.
        markers: the list the run's writer sends to ``/episode`` (``(t_s, json_text)``), appended to here.
    """

    def __init__(self, plan: EpisodePlan, metadata: dict, markers: list) -> None:
        self.plan, self.metadata, self.markers = plan, dict(metadata), markers
        self.phase = "idle"  # idle -> episode <-> reset -> done
        self.index = 0  # the episode being recorded (or, in a reset, the next one)
        self.attempt = 0
        self._phase_end = 0.0
        self._started = 0.0
        #: the kept episodes: dicts of index, attempt, start_s, end_s, reason
        self.kept: list[dict] = []
        self.discarded = 0
        self._end_now = self._rerecord = self._stop = False

    # the keys' thread: flags only -----------------------------------------------------------------
    def end_early(self) -> None:
        """End the episode (or the reset) at the next tick."""
        self._end_now = True

    def rerecord(self) -> None:
        """Re-record: the attempt under way (or, in a reset, the episode just ended) is discarded."""
        self._rerecord = True

    def stop(self) -> None:
        """Stop the session: the episode under way is kept, cut short."""
        self._stop = True

    def keys(self) -> dict:
        """Key -> action for :class:`~exoframe.cli.estop_key.EstopKeyListener` (LeRobot's arrows and Esc,
        and letters for terminals without them)."""
        return {"right": self.end_early, "n": self.end_early, "left": self.rerecord, "r": self.rerecord,
                "esc": self.stop, "q": self.stop}

    # the loop's thread ---------------------------------------------------------------------------
    def before_tick(self, session, i: int, t: float) -> None:  # noqa: ARG002 - the session's hook signature
        """Called by the session before every tick at session time ``t``, s."""
        ph = self.phase
        if ph == "idle":
            self._start_episode(session, t)
            return
        if ph == "done":
            return
        if self._stop:
            self._stop = False
            if ph == "episode":
                self._end_episode(session, t, "stop")
            self._finish(session, "episodes: stopped by key")
            return
        if self._rerecord:
            self._rerecord = self._end_now = False
            if ph == "episode":
                self._mark(t, "discard", reason="key")
                self.discarded += 1
                self._start_reset(session, t)
            elif self.kept:  # in the reset after an episode: that episode is recorded again
                ep = self.kept.pop()
                self.index = ep["episode_index"]
                self.discarded += 1
                self._mark(t, "discard", episode_index=ep["episode_index"], attempt=ep["attempt"], reason="key")
            return
        if t >= self._phase_end - 1e-9 or self._end_now:
            why = "key" if self._end_now else "time"
            self._end_now = False
            if ph == "episode":
                self._end_episode(session, t, why)
                if len(self.kept) >= self.plan.episodes:
                    self._finish(session, "")
                else:
                    self._start_reset(session, t)
            else:
                self._start_episode(session, t)

    def close(self, t: float) -> None:
        """At the session's end: an episode still under way ends there (``session_end``)."""
        if self.phase == "episode":
            self._end_episode(None, t, "session_end")
        self.phase = "done"

    def summary(self) -> dict:
        """The episodes kept (index, attempt, start/end s, ticks' reason) for ``summary.json``."""
        return {**self.plan.to_json(), "kept": list(self.kept), "discarded": self.discarded}

    # transitions --------------------------------------------------------------------------------
    def _mark(self, t: float, event: str, **fields) -> None:
        rec = {"event": event, "episode_index": self.index, "attempt": self.attempt, **fields}
        self.markers.append((t, json.dumps(rec, separators=(",", ":"))))

    def _start_episode(self, session, t: float) -> None:
        self.phase, self._started, self._phase_end = "episode", t, t + self.plan.episode_s
        self.attempt += 1
        if session is not None and not session.master.engaged:
            session.master.engage()
        self._mark(t, "start", task=self.plan.task, **self.metadata)

    def _end_episode(self, session, t: float, reason: str) -> None:
        self._mark(t, "end", reason=reason)
        self.kept.append({"episode_index": self.index, "attempt": self.attempt, "start_s": self._started,
                          "end_s": t, "reason": reason})
        self.index += 1

    def _start_reset(self, session, t: float) -> None:
        self.phase, self._phase_end = "reset", t + self.plan.reset_s
        session.master.disengage()  # the slave holds while the operator and the scene are reset

    def _finish(self, session, reason: str) -> None:
        self.phase = "done"
        session.master.disengage()
        session.request_stop(reason)


def episode_metadata(profile, session) -> dict:
    """Each episode's metadata: the operator's profile, the master device, and every plugin by kind."""
    names = dict(session.plugin_names)
    return {"profile": profile.name, "device": names.get("master"), "plugins": names}
