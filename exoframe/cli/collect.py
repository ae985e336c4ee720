"""``exoframe run --task ... --episodes N --episode-s T --reset-s R``: the CLI side of the episode loop
(:mod:`exoframe.runtime.episodes`): its flags, the session sized for them, and the loop attached to the session."""

from __future__ import annotations

from exoframe.exceptions import ConfigError
from exoframe.runtime.episodes import EpisodeLoop, check_plan, episode_metadata

KEYS_HELP = "right arrow / n: end the episode or reset now; left arrow / r: re-record; Esc / q: stop"


def add_episode_args(p) -> None:
    """``--task``, ``--episodes``, ``--episode-s``, ``--reset-s`` on the ``run`` parser."""
    p.add_argument("--task", default=None, help="label the recording (each episode) with this task, e.g. "
                                                "\"wipe the table\" (a dataset's task; default: teleoperation)")
    p.add_argument("--episodes", type=int, default=None, metavar="N",
                   help="record N episodes in this session (LeRobot's record loop; replaces --duration; "
                        f"keys: {KEYS_HELP})")
    p.add_argument("--episode-s", type=float, default=10.0, metavar="T", help="episode length, s (default 10)")
    p.add_argument("--reset-s", type=float, default=5.0, metavar="R",
                   help="reset between episodes, s (default 5; the slave holds)")


def prepare(args):
    """Check the episode flags and size the session for them (``args.duration``); the plan is None for a plain
    run, which ``--task`` alone labels as one episode."""
    if args.task is not None and not args.task.strip():
        raise ConfigError("--task must be a non-empty description of the task, e.g. --task \"wipe the table\"")
    if args.episodes is None:
        return None
    if getattr(args, "role", "both") != "both" or getattr(args, "link", "inprocess") != "inprocess":
        raise ConfigError("--episodes runs an in-process session (--role both --link inprocess); a networked "
                          "station has no episode loop yet")
    plan = check_plan(args.episodes, args.episode_s, args.reset_s, args.task, args.rate)
    args.duration = plan.session_s(args.rate)
    return plan


def extras(plan, task: str | None) -> dict:
    """What the run's options carry for the recording: the task, the plan and the marker list."""
    out = {"task": plan.task if plan is not None else (task.strip() if task else None)}
    if plan is not None:
        out.update(episode_plan=plan.to_json(), episode_markers=[])
    return out


def attach(session, profile, plan) -> EpisodeLoop | None:
    """The episode loop of ``session`` (None without a plan), kept in its options for the summary."""
    if plan is None:
        return None
    loop = EpisodeLoop(plan, episode_metadata(profile, session), session.opts.extras["episode_markers"])
    session.opts.extras["episode_loop"] = loop
    return loop
