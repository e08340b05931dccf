"""Distributed evaluation: the benchmark's episode chunks as Ray tasks (``evaluate.py --ray-address``).

Every (env id, policy) job of :func:`agents.harness.benchmark.run_benchmark` is cut into chunks of
``--batch`` episodes, the same chunks a local run steps through the vector env; each chunk is one
Ray task (:func:`agents.harness.episodes.run_episodes` on those seeds, ``first`` = the chunk's episode
index), scheduled wherever the cluster has a free CPU. The chunks come back in their order and
are joined, so the metrics, series and trajectories are those of a local run: same seeds, same
chunks, same numbers (bitwise for a deterministic policy; the test compares them).

Where the chunks run: ``--ray-address local`` starts Ray on this machine (``--ray-cpus`` CPUs,
default all); ``auto`` joins the cluster this host is part of (``ray start --head`` on one host,
``ray start --address=<head>:6379`` on the others); ``<head>:6379`` or ``ray://<head>:10001``
name one. Policies given by path are sent as absolute paths: every node must read them at that
path (a shared file system), as it must import ``package.module:factory`` policies (the package
installed on every node). Policy objects are serialized to the workers by Ray.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, Protocol

from ..cli import set_torch_threads
from ..rayutil import init_ray
from .episodes import is_import_spec, is_registered, run_episodes

if TYPE_CHECKING:
    from .progress import BenchmarkProgress


def _absolute(target):
    """Agent folders as absolute paths (Ray workers need not share the driver's working directory)."""

    if isinstance(target, str) and not (is_registered(target) or is_import_spec(target)) and os.path.exists(target):
        return os.path.abspath(target)
    return target


def _chunk_task(target, env_id, seeds, first, batch, env_kwargs, backend, traj_episodes):
    """One Ray task: a chunk of episodes. A worker is an entry point: it sets its torch threads."""

    set_torch_threads()
    kw = dict(batch=batch, env_kwargs=env_kwargs, backend=backend, traj_episodes=traj_episodes, first=first)
    return run_episodes(target, env_id, seeds, **kw)


class RayRunOptions(Protocol):
    """What :func:`run_jobs_on_ray` reads of the benchmark's options (``benchmark.BenchmarkOptions``, typed
    structurally: the benchmark imports this module, so naming its class here would close an import cycle)."""

    ray_address: str | None
    ray_cpus: int | None
    batch: int
    env_kwargs: dict[str, Any]
    backend: str
    traj_episode: int


def run_jobs_on_ray(
    jobs: Sequence[tuple[str, str, Any]],
    seeds: list[int],
    opts: RayRunOptions,
    progress: BenchmarkProgress | None = None,
) -> dict[tuple[str, str], tuple[list[dict], dict]]:
    """``{(env_id, label): (metrics, series)}`` as :func:`agents.harness.episodes.run_episodes` returns them,
    computed as Ray tasks of ``opts.batch`` episodes each.

    Parameters
    ----------
    jobs : list of (env_id, label, target)
        The benchmark's jobs (:func:`agents.harness.benchmark._jobs`).
    seeds : list of int
        The episodes' seeds (episode ``i`` has ``seeds[i]``).
    opts : RayRunOptions (a BenchmarkOptions)
        ``ray_address``, ``ray_cpus``, ``batch``, ``env_kwargs``, ``backend``, ``traj_episode``.
    progress : agents.harness.progress.BenchmarkProgress or None
        Advanced by a chunk's frames and episodes when it returns; a job finishes with its last chunk.
    """
    ray = init_ray(opts.ray_address, opts.ray_cpus, what="--ray-address")
    task = ray.remote(num_cpus=1)(_chunk_task)
    traj = (opts.traj_episode,)
    pending: dict[Any, tuple[int, str, str, int, int]] = {}  # Ray's object ref -> the chunk
    parts: dict[tuple[str, str], dict[int, tuple[list[dict], dict[str, Any]]]] = {}
    left: dict[int, int] = {}
    for i, (env_id, label, target) in enumerate(jobs):
        target = _absolute(target)
        for start in range(0, len(seeds), opts.batch):
            chunk = seeds[start : start + opts.batch]
            ref = task.remote(target, env_id, chunk, start, opts.batch, opts.env_kwargs, opts.backend, traj)
            pending[ref] = (i, env_id, label, start, len(chunk))
            left[i] = left.get(i, 0) + 1
    refs = list(pending)
    while refs:
        done, refs = ray.wait(refs, num_returns=1)
        for ref in done:
            i, env_id, label, start, n = pending[ref]
            part = parts.setdefault((env_id, label), {})[start] = ray.get(ref)  # a failed task raises here
            left[i] -= 1
            if progress is not None:
                progress.advance(i, part[1]["frames"], n)
                if not left[i]:
                    progress.finish(i)
    results = {}
    for key, by_start in parts.items():
        metrics, pixel_err, trajs, frames = [], [], {}, 0
        for start in sorted(by_start):
            m, s = by_start[start]
            metrics += m
            pixel_err += s["pixel_err"]
            trajs.update(s["traj"])
            frames += s["frames"]
        results[key] = (metrics, {"pixel_err": pixel_err, "traj": trajs, "frames": frames})
    return results
