"""The replay minimum: each sample's cost with the host's interference taken out.

A benchmark round here is deterministic: the same session (or the same target stream) computes the same
numbers every time it is run. Sample k of every round is therefore the same work, and the rounds differ
only in what the host did meanwhile (a stolen time slice, an interrupt, a busy neighbour on the shared
core). The smallest of sample k's times over R identical replays is the best estimate of what that work
costs, for the reason the ``timeit`` documentation gives for taking a minimum: higher values are caused
by other processes interfering, not by the code. Percentiles over the samples' minima then describe the
spread of the work itself (a tick with more IK iterations, a contact), not of the host.

A round keeps its per-sample times under :data:`SAMPLES_KEY` (a numpy array, never printed) and a digest
of what it computed under :data:`DIGEST_KEY`. :func:`replay_minimum` refuses rounds whose digests differ:
they were not replays of the same work, and their minimum would mean nothing.
"""

from __future__ import annotations

import hashlib

import numpy as np

#: per-sample times of one round, µs (numpy array; dropped from the printed result)
SAMPLES_KEY = "samples_us"
#: a digest of what the round computed; equal digests mark identical replays
DIGEST_KEY = "replay_digest"


def digest(*arrays: np.ndarray) -> str:
    """A short hash of the arrays' bytes: what a round computed (its final state, its last solution)."""
    h = hashlib.blake2b(digest_size=8)
    for a in arrays:
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    return h.hexdigest()


def replay_minimum(samples: list[np.ndarray]) -> dict:
    """``{"p50_us", "p99_us", "max_us", "replays"}`` of the per-sample minimum over the rounds' samples.

    Raises ``ValueError`` if fewer than two rounds are given or their lengths differ (not replays).
    """
    if len(samples) < 2:
        raise ValueError(f"a replay minimum needs at least 2 rounds, got {len(samples)}")
    n = {len(s) for s in samples}
    if len(n) != 1:
        raise ValueError(f"rounds of different lengths {sorted(n)} are not replays of the same work")
    m = np.min(np.vstack(samples), axis=0)
    p50, p99 = np.percentile(m, [50, 99])
    return {"p50_us": float(p50), "p99_us": float(p99), "max_us": float(m.max()), "replays": len(samples)}


def strip_samples(d):
    """A copy of a result without its per-sample arrays and digests (what gets printed)."""
    if isinstance(d, dict):
        return {k: strip_samples(v) for k, v in d.items() if k not in (SAMPLES_KEY, DIGEST_KEY)}
    if isinstance(d, list):
        return [strip_samples(v) for v in d]
    return d
