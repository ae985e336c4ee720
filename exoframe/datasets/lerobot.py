"""``exoframe record export FILES... --lerobot DIR``: recordings as one LeRobotDataset (format v3.0) on disk.

Written with pyarrow alone (the main install never pulls torch), against LeRobot's v3.0 layout:

* ``meta/info.json``: ``codebase_version`` ``v3.0``, ``fps``, totals, ``splits``, ``data_path``, ``features``
  (dtype, shape and per-component ``names`` of every feature);
* ``meta/stats.json``: per feature ``min``, ``max``, ``mean``, ``std``, ``count``, ``q01`` .. ``q99`` over all
  frames of the dataset;
* ``meta/tasks.parquet``: the task table (index: the task text, column ``task_index``), one for all recordings;
* ``meta/episodes/chunk-000/file-000.parquet``: one row per episode (``episode_index``, ``tasks``, ``length``,
  ``dataset_from_index`` / ``dataset_to_index``, the data and meta file indices, per-episode ``stats/...``), plus
  exoframe's own columns (``exoframe/source``, ``exoframe/profile``, ``exoframe/device``, ``exoframe/plugins``,
  ``exoframe/recording_episode``, ``exoframe/start_s``);
* ``data/chunk-000/file-000.parquet``: one row per frame.

**Resampling.** The ticks (500 Hz / 1 kHz) are resampled onto the grid ``t0 + k / fps`` of each episode
(``k = 0 ..`` while the grid time is at or before the episode's last tick; ``timestamp`` is ``k / fps``): every
component of every feature is interpolated linearly in time between the two ticks around the grid time (at a
tick's own time: that tick's value; the pose action's quaternion is interpolated component-wise and normalised).
The error against the recording is therefore bounded: a frame's value lies between its two neighbouring ticks'
values ``a`` and ``b``, so it differs from the nearer one by at most ``|b - a| / 2``, and from the underlying
smooth signal by at most ``h^2 max|f''| / 8`` (``h``: the tick period); stored as float32, a further relative
``6e-8``. On the sim clock with ``fps`` dividing the rate every grid time is a tick time: the frames are the
ticks' values exactly (to float32).
"""

from __future__ import annotations

import json
import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from exoframe.datasets.episodes import episode_spans
from exoframe.datasets.source import Source, read_source
from exoframe.exceptions import ExoframeError

CODEBASE_VERSION = "v3.0"
#: LeRobot's defaults for the chunking fields of info.json
CHUNKS_SIZE, DATA_FILE_MB, VIDEO_FILE_MB = 1000, 100, 200
QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
EPISODES_PATH = "meta/episodes/chunk-000/file-000.parquet"
POSE_NAMES = ["x", "y", "z", "qx", "qy", "qz", "qw"]
WRENCH_NAMES = ["force_x", "force_y", "force_z", "torque_x", "torque_y", "torque_z"]
ARM_NAMES = ["upper_arm_length", "forearm_length"]
MAX_FPS = 1000.0


class ExportError(ExoframeError, ValueError):
    """Recordings that cannot go into one dataset (mixed joint counts, bad options): one line naming why."""


@dataclass
class ExportResult:
    """What an export wrote and what it dropped."""

    root: Path
    episodes: int
    frames: int
    tasks: list[str]
    dropped: list[str] = field(default_factory=list)
    recorded_s: float = 0.0
    export_s: float = 0.0

    @property
    def speed(self) -> float:
        """Recorded seconds exported per wall second."""
        return self.recorded_s / self.export_s if self.export_s > 0 else float("inf")


def interpolate(t_s: np.ndarray, values: np.ndarray, grid_s: np.ndarray) -> np.ndarray:
    """Linear interpolation of each column of ``values`` (rows at ascending times ``t_s``) at ``grid_s`` (within
    ``[t_s[0], t_s[-1]]``)."""
    k = np.clip(np.searchsorted(t_s, grid_s, side="right") - 1, 0, max(0, len(t_s) - 2))
    if len(t_s) == 1:
        return np.repeat(values[:1], len(grid_s), axis=0)
    t0, t1 = t_s[k], t_s[k + 1]
    u = ((grid_s - t0) / (t1 - t0))[:, None]
    return values[k] * (1.0 - u) + values[k + 1] * u


def _features(src: Source, action: str) -> dict:
    f32 = "float32"
    slave = src.slave_joints
    act_names = list(slave) if action == "joints" else list(POSE_NAMES)
    return {
        "observation.state": {"dtype": f32, "shape": [len(slave)], "names": list(slave)},
        "observation.exo_state": {"dtype": f32, "shape": [len(src.exo_joints) + 2],
                                  "names": list(src.exo_joints) + ARM_NAMES},
        "observation.wrench": {"dtype": f32, "shape": [6], "names": list(WRENCH_NAMES)},
        "action": {"dtype": f32, "shape": [len(act_names)], "names": act_names},
        "timestamp": {"dtype": f32, "shape": [1], "names": None},
        "frame_index": {"dtype": "int64", "shape": [1], "names": None},
        "episode_index": {"dtype": "int64", "shape": [1], "names": None},
        "index": {"dtype": "int64", "shape": [1], "names": None},
        "task_index": {"dtype": "int64", "shape": [1], "names": None},
    }


def _check_compatible(sources: list[Source], action: str) -> None:
    ref = sources[0]
    for s in sources[1:]:
        for what, a, b in (("slave", ref.slave_joints, s.slave_joints), ("exoskeleton", ref.exo_joints,
                                                                          s.exo_joints)):
            if len(a) != len(b):
                raise ExportError(f"{s.path}: its {what} has {len(b)} joints ({', '.join(b)}) but {ref.path} has "
                                  f"{len(a)} ({', '.join(a)}): one dataset holds one joint count; export them "
                                  "into separate datasets")
    if action == "joints":
        for s in sources:
            if s.slave_qc is None:
                raise ExportError(f"{s.path}: no /slave/joint_command channel (recorded before exoframe recorded "
                                  "the commanded joints): export it with --action pose")


def _episode_frames(src: Source, first: int, stop: int, fps: float, action: str) -> dict:
    """The feature arrays of one episode resampled at ``fps`` (see the module's docstring)."""
    t = (src.t_ns[first:stop] - src.t_ns[first]) * 1e-9
    n = int(np.floor(t[-1] * fps + 1e-6)) + 1
    grid = np.arange(n) / fps
    sl = slice(first, stop)
    arm = src.arm_m[sl].copy()
    nominal = src.session.get("arm_lengths_mm") or {}
    for j, key in enumerate(("upper_arm", "forearm")):  # not sensed: the profile's length
        bad = ~np.isfinite(arm[:, j])
        if bad.any():
            arm[bad, j] = float(nominal.get(key, np.nan)) * 1e-3
    wrench = np.nan_to_num(src.wrench[sl], nan=0.0)  # a slave that does not estimate it: zero, as no contact
    act = src.slave_qc[sl] if action == "joints" else src.target[sl]
    out = {"observation.state": interpolate(t, src.slave_q[sl], grid),
           "observation.exo_state": interpolate(t, np.hstack([src.exo_q[sl], arm]), grid),
           "observation.wrench": interpolate(t, wrench, grid),
           "action": interpolate(t, act, grid)}
    if action == "pose":
        q = out["action"][:, 3:]
        q /= np.linalg.norm(q, axis=1, keepdims=True)
    out["timestamp"] = grid
    return out


def _stats(values: np.ndarray) -> dict:
    """LeRobot's per-feature statistics over the rows of ``values`` (n, d)."""
    v = values.astype(np.float64).reshape(len(values), -1)
    out = {"min": v.min(0), "max": v.max(0), "mean": v.mean(0), "std": v.std(0),
           "count": np.array([len(v)])}
    qs = np.quantile(v, QUANTILES, axis=0)
    for q, row in zip(QUANTILES, qs):
        out[f"q{int(round(q * 100)):02d}"] = row
    return out


def _fixed_list(a: np.ndarray, dtype):
    import pyarrow as pa

    a = np.ascontiguousarray(a, dtype=dtype)
    return pa.FixedSizeListArray.from_arrays(pa.array(a.ravel()), a.shape[1])


def _write_tasks(path: Path, tasks: list[str]) -> None:
    """The task table as pandas writes a DataFrame indexed by task (LeRobot reads it with ``pd.read_parquet``)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    pandas_meta = {"index_columns": ["__index_level_0__"],
                   "column_indexes": [{"name": None, "field_name": None, "pandas_type": "unicode",
                                       "numpy_type": "object", "metadata": {"encoding": "UTF-8"}}],
                   "columns": [{"name": "task_index", "field_name": "task_index", "pandas_type": "int64",
                                "numpy_type": "int64", "metadata": None},
                               {"name": None, "field_name": "__index_level_0__", "pandas_type": "unicode",
                                "numpy_type": "object", "metadata": None}],
                   "creator": {"library": "pyarrow", "version": pa.__version__}, "pandas_version": "2.2.0"}
    table = pa.table({"task_index": pa.array(np.arange(len(tasks), dtype=np.int64)),
                      "__index_level_0__": pa.array(tasks, pa.string())})
    table = table.replace_schema_metadata({b"pandas": json.dumps(pandas_meta).encode()})
    pq.write_table(table, path)


def export_lerobot(files, root: str | Path, fps: float = 50.0, action: str = "joints",
                   robot_type: str | None = None, force: bool = False) -> ExportResult:
    """Export ``files`` (exoframe recordings) into a new LeRobotDataset v3.0 at ``root`` (see the module).

    ``root`` must not exist or be empty (``force``: or hold a LeRobot dataset, ``meta/info.json``, which is
    replaced); the dataset is written beside it and moved into place whole.

    Raises:
        ExportError: bad ``fps`` / ``action``, ``root`` not empty, mixed joint counts, no episode at all.
        RecordingError: a file that is not an exoframe recording.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    t_start = time.perf_counter()
    if action not in ("joints", "pose"):
        raise ExportError(f"--action must be 'joints' (the slave's commanded joints) or 'pose' (the scaled "
                          f"target pose), got {action!r}")
    if not (np.isfinite(fps) and 0 < fps <= MAX_FPS):
        raise ExportError(f"--fps must be a frame rate in (0, {MAX_FPS:g}] Hz, got {fps:g}")
    if float(fps).is_integer():
        fps = int(fps)
    root = Path(root)
    replace = force and (root / "meta" / "info.json").is_file()
    if root.exists() and not replace and (not root.is_dir() or any(root.iterdir())):
        raise ExportError(f"{root}: exists and is not an empty directory; give a new dataset directory (--force "
                          "replaces a LeRobot dataset, a directory with meta/info.json)")
    files = [Path(f) for f in files]
    if not files:
        raise ExportError("no recordings given")
    sources = [read_source(f, pose=action == "pose") for f in files]
    _check_compatible(sources, action)
    for s in sources:
        rate = float(s.session.get("rate_hz") or 0)
        if rate and fps > rate + 1e-9:
            raise ExportError(f"--fps {fps:g} is above {s.path}'s tick rate {rate:g} Hz")
    features = _features(sources[0], action)
    vec_keys = ["observation.state", "observation.exo_state", "observation.wrench", "action"]
    tasks: list[str] = []
    cols = {k: [] for k in features}
    episodes, dropped = [], []
    recorded_s, total = 0.0, 0
    for s in sources:
        spans, drop = episode_spans(s)
        dropped += drop
        for sp in spans:
            fr = _episode_frames(s, sp.first, sp.stop, fps, action)
            n = len(fr["timestamp"])
            if sp.task not in tasks:
                tasks.append(sp.task)
            ep = len(episodes)
            fr["frame_index"] = np.arange(n)
            fr["episode_index"] = np.full(n, ep)
            fr["index"] = np.arange(total, total + n)
            fr["task_index"] = np.full(n, tasks.index(sp.task))
            for k in features:
                cols[k].append(fr[k])
            episodes.append({"episode_index": ep, "tasks": [sp.task], "length": n,
                             "dataset_from_index": total, "dataset_to_index": total + n,
                             "stats": {k: _stats(fr[k].reshape(n, -1)) for k in features},
                             "source": str(s.path), "recording_episode": sp.index_in_recording,
                             "start_s": float(s.t_ns[sp.first] * 1e-9), "meta": sp.metadata,
                             "slave_joints": s.slave_joints})
            total += n
            recorded_s += (s.t_ns[sp.stop - 1] - s.t_ns[sp.first]) * 1e-9 + 1.0 / float(s.session["rate_hz"])
    if not episodes:
        raise ExportError("no whole episode in " + ", ".join(str(f) for f in files)
                          + (": " + "; ".join(dropped) if dropped else ""))
    data = {k: np.concatenate(v) for k, v in cols.items()}
    tmp = root.parent / f".{root.name}.export-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        (tmp / "meta" / "episodes" / "chunk-000").mkdir(parents=True)
        (tmp / "data" / "chunk-000").mkdir(parents=True)
        table = {}
        for k, ft in features.items():
            if k in vec_keys:
                table[k] = _fixed_list(data[k], np.float32)
            else:
                table[k] = pa.array(data[k].astype(np.float32 if ft["dtype"] == "float32" else np.int64))
        pq.write_table(pa.table(table), tmp / DATA_PATH.format(chunk_index=0, file_index=0))
        _write_tasks(tmp / "meta" / "tasks.parquet", tasks)
        ep_cols = {"episode_index": pa.array([e["episode_index"] for e in episodes], pa.int64()),
                   "tasks": pa.array([e["tasks"] for e in episodes], pa.list_(pa.string())),
                   "length": pa.array([e["length"] for e in episodes], pa.int64()),
                   "data/chunk_index": pa.array([0] * len(episodes), pa.int64()),
                   "data/file_index": pa.array([0] * len(episodes), pa.int64()),
                   "dataset_from_index": pa.array([e["dataset_from_index"] for e in episodes], pa.int64()),
                   "dataset_to_index": pa.array([e["dataset_to_index"] for e in episodes], pa.int64()),
                   "meta/episodes/chunk_index": pa.array([0] * len(episodes), pa.int64()),
                   "meta/episodes/file_index": pa.array([0] * len(episodes), pa.int64())}
        for k in features:
            for stat in episodes[0]["stats"][k]:
                dt = pa.int64() if stat == "count" else pa.float64()
                ep_cols[f"stats/{k}/{stat}"] = pa.array([e["stats"][k][stat].tolist() for e in episodes],
                                                        pa.list_(dt))
        ep_cols["exoframe/source"] = pa.array([e["source"] for e in episodes], pa.string())
        ep_cols["exoframe/recording_episode"] = pa.array([e["recording_episode"] for e in episodes], pa.int64())
        ep_cols["exoframe/start_s"] = pa.array([e["start_s"] for e in episodes], pa.float64())
        for key in ("profile", "device"):
            ep_cols[f"exoframe/{key}"] = pa.array([e["meta"].get(key) for e in episodes], pa.string())
        ep_cols["exoframe/plugins"] = pa.array([json.dumps(e["meta"].get("plugins") or {}) for e in episodes],
                                               pa.string())
        ep_cols["exoframe/slave_joints"] = pa.array([e["slave_joints"] for e in episodes], pa.list_(pa.string()))
        pq.write_table(pa.table(ep_cols), tmp / EPISODES_PATH)
        stats = {k: {s: v.tolist() for s, v in _stats(data[k].reshape(total, -1)).items()} for k in features}
        (tmp / "meta" / "stats.json").write_text(json.dumps(stats, indent=2))
        plugins = sources[0].session.get("plugins", {})
        info = {"codebase_version": CODEBASE_VERSION,
                "robot_type": robot_type or (plugins.get("slave") or {}).get("name"),
                "total_episodes": len(episodes), "total_frames": total, "total_tasks": len(tasks),
                "chunks_size": CHUNKS_SIZE, "data_files_size_in_mb": DATA_FILE_MB,
                "video_files_size_in_mb": VIDEO_FILE_MB, "fps": fps, "splits": {"train": f"0:{len(episodes)}"},
                "data_path": DATA_PATH, "video_path": None, "features": features}
        (tmp / "meta" / "info.json").write_text(json.dumps(info, indent=4))
        if replace:
            shutil.rmtree(root)
        elif root.exists():
            root.rmdir()
        os.replace(tmp, root)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return ExportResult(root, len(episodes), total, tasks, dropped, recorded_s, time.perf_counter() - t_start)
