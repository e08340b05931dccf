"""The loader registry: saved agents that are not SB3 agent folders (an RLlib run, say) plug in here.

The harness asks :func:`loader_for` what a path is; a :class:`Loader` that claims it checks it, loads it as a
policy (the baselines' ``predict`` protocol) and says where it came from. A path no loader claims is an SB3
agent folder (:func:`agents.files.loading.load_agent`). A back end registers its loader with
:func:`register_loader` when its module is imported; the built-in ones (:data:`PLUGINS`) are imported on the
first lookup. None of them imports its back end then: RLlib's loader recognises and checks a folder by its
files, and needs Ray only to load it (one line naming the install command if Ray is missing).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Loader:
    """How the harness finds, checks, loads and describes one kind of saved agent."""

    kind: str
    """A short name (``"rllib"``)."""
    claims: Callable[[str], bool]
    """Whether a path is of this kind, from its file names alone (no back end imported)."""
    load: Callable[[str], Any]
    """The policy at a path (``predict`` on raw observations, physical-unit actions)."""
    check: Callable[[str], None]
    """Fail early, naming the path, before a run (without the back end where it can)."""
    origin: Callable[[str], dict[str, Any]]
    """Where the policy at a path came from (the benchmark's provenance, JSON data)."""


PLUGINS = {"rllib": "agents.scale.rllib_policy"}
"""Built-in loaders: kind -> the module that registers it when imported (imported at the first lookup)."""

_LOADERS: dict[str, Loader] = {}


def register_loader(loader: Loader) -> None:
    """Add ``loader`` (replacing one of the same kind)."""
    _LOADERS[loader.kind] = loader


def loader_for(target: str) -> Loader | None:
    """The registered loader that claims ``target`` (a path), or None (an SB3 agent folder, or nothing)."""
    for kind, module in PLUGINS.items():
        if kind not in _LOADERS:
            importlib.import_module(module)  # registers its loader
    return next((loader for loader in _LOADERS.values() if loader.claims(target)), None)
