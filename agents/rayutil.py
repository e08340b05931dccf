"""Ray, the optional extra: importing it with a one-line install hint, and starting or joining a cluster.

Everything in the package works without Ray; the scale-out commands (``uavtrack-sweep``,
``uavtrack-rllib``, ``evaluate.py --ray-address``) need the extra::

    pip install -e ".[ray]"        # ray[rllib,tune]==2.60.0 (pins gymnasium 1.2.2, inside our range)

Without it they stop with :class:`MissingExtraError`, which the commands print as one line
and exit 2 (:func:`agents.cli.run_main`).

Where the work runs (:func:`init_ray`): ``address=None`` starts a local Ray on this machine
(``ray.init()``, its CPUs); ``"auto"`` joins the cluster this host belongs to (``ray start
--head`` on one host, ``ray start --address=<head>:6379`` on the others); ``"ray://host:10001"``
connects a client to a remote head. Ray's workers inherit :data:`agents.cli.TORCH_THREADS_ENV`
(``UAVTRACK_TORCH_THREADS``, default 1) through the job's runtime environment.
"""

from __future__ import annotations

import importlib
import os
from types import ModuleType
from typing import Any

from .cli import TORCH_THREADS_ENV
from .errors import MissingExtraError

__all__ = ["RAY_EXTRA", "RAY_PIN", "MissingExtraError", "init_ray", "require_module", "require_ray"]

RAY_EXTRA = 'pip install -e ".[ray]" in a checkout, pip install "uavtrack[ray]" otherwise'
"""The install commands the missing-extra errors print."""

RAY_PIN = "ray[rllib,tune]==2.60.0"
"""What the extra installs (pyproject.toml ``[project.optional-dependencies] ray``)."""


def require_ray(what: str) -> ModuleType:
    """``import ray`` for ``what`` (a command or feature name), or :class:`MissingExtraError` naming
    the install command."""
    try:
        import ray  # lazy: ray is an optional extra
    except ImportError:
        raise MissingExtraError(f"{what} needs Ray, an optional extra: {RAY_EXTRA}  (installs {RAY_PIN})") from None
    return ray


def require_module(module: str, what: str) -> ModuleType:
    """``import module`` (e.g. ``ray.tune``, ``ray.rllib``) for ``what``, else :class:`MissingExtraError`."""

    require_ray(what)
    try:
        return importlib.import_module(module)
    except ImportError as e:
        raise MissingExtraError(f"{what} needs {module} ({e}): {RAY_EXTRA}  (installs {RAY_PIN})") from None


def init_ray(address: str | None = None, num_cpus: int | None = None, what: str = "this command") -> ModuleType:
    """Start (``address=None``: a local instance, ``num_cpus`` of this machine) or join (``"auto"``,
    ``"<host>:6379"``, ``"ray://<host>:10001"``) a Ray cluster, unless this process is already
    connected. Returns the ``ray`` module.

    Workers get ``UAVTRACK_TORCH_THREADS`` (this process's value, default 1) and
    ``OMP_NUM_THREADS`` through the runtime environment, so every torch in the job runs on the
    thread count the entry point chose. ``ray.init`` is called only here, by entry points.
    """

    ray = require_ray(what)
    if ray.is_initialized():
        return ray
    threads = os.environ.get(TORCH_THREADS_ENV, "").strip() or "1"
    env_vars = {TORCH_THREADS_ENV: threads, "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS", threads)}
    kwargs: dict[str, Any] = dict(
        address=address,
        include_dashboard=False,
        log_to_driver=False,
        configure_logging=True,
        logging_level="warning",
        runtime_env={"env_vars": env_vars},
    )
    if address is None and num_cpus is not None:
        kwargs["num_cpus"] = int(num_cpus)
    try:
        ray.init(**kwargs)
    except ConnectionError as e:
        raise ValueError(
            f"--ray-address {address}: no Ray cluster there ({e}); start one with `ray start --head`"
        ) from None
    return ray
