"""Target models: a registry of how the ground target chooses its inputs.

The truth integrates the target as a unicycle on the ground (:func:`uavtrack_env.dynamics.target_rates`:
``h' = omega``, ``v' = (v_c - v) / tau_speed``): heading rate ``omega`` and a speed that follows
a commanded ``v_c`` with time constant ``TargetParams.tau_speed``. A target model decides
``(omega, v_c)``, piecewise constant in *segments* of whole frames: the core asks the model
for a first segment at every reset and, when a segment's frames run out (the step counts
them down, ``I.SEG``), for the next one.
The kernels know no model; they only integrate the inputs in ``F.W0, F.W1``.

A :class:`TargetModel` names its parameters (the :class:`~uavtrack_env.params.TargetParams`
fields it reads), its steps (``first``, ``next``: ``(rng, target, frame_rate, x, data) ->
(frames, omega, v_c)``, with ``rng`` the env's target stream, ``target`` the TargetParams, ``x``
the env's target state ``(t_n, t_e, t_d, heading, speed)`` and ``data`` its per-env data), and
its per-env data (``new_data(target, rng)``, made at each reset, kept in
``BatchCore.target_data[i]``). ``TargetParams.model`` picks an entry by name; :func:`register`
adds one (the recipe: ``docs/developing.md``, "Adding a target model").
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .dynamics import maneuver_segment

FOREVER = int(np.iinfo(np.int64).max)
"""Frames of a segment that never ends (the step's count-down never reaches 0)."""

HEADING, SPEED = 3, 4
"""Indices of the heading [rad] and the speed [m/s] in a model's target state ``x``."""

Segment = Callable[..., tuple[Any, float, float]]
"""``(rng, target, frame_rate, x, data) -> (frames, omega [rad/s], v_c [m/s])``."""


@dataclass(frozen=True)
class TargetModel:
    """One entry of :data:`MODELS` (module docstring).

    ``name`` the value of ``TargetParams.model``; ``params`` the TargetParams fields the model
    reads beyond the start's ``speed_min`` / ``speed_max``; ``first`` the segment at a reset;
    ``next`` the segment after one ends (None: ``first`` returns :data:`FOREVER` frames);
    ``speed_lag`` whether its ``v_c`` differs from the speed, so that the speed lag
    ``1 / tau_speed`` is live and must be stable under RK4 (:meth:`EnvConfig._check_rk4_step`);
    ``new_data`` the per-env data made at each reset (None: none); ``doc`` one line.
    """

    name: str
    params: tuple[str, ...]
    first: Segment
    next: Segment | None = None
    speed_lag: bool = False
    new_data: Callable[[Any, np.random.Generator], Any] | None = None
    doc: str = ""


MODELS: dict[str, TargetModel] = {}
"""The registered target models by name (:func:`register` adds to it)."""


def register(model: TargetModel, replace: bool = False) -> TargetModel:
    """Add ``model`` to :data:`MODELS`; ValueError if it is no TargetModel or its name is taken
    (unless ``replace``)."""
    if not isinstance(model, TargetModel):
        raise ValueError(f"model must be a TargetModel, got {type(model).__name__}")
    if not isinstance(model.name, str) or not model.name:
        raise ValueError(f"TargetModel.name = {model.name!r} must be a non-empty string")
    if model.name in MODELS and not replace:
        raise ValueError(f"target model {model.name!r} is already registered (one of {names()})")
    MODELS[model.name] = model
    return model


def unregister(name: str) -> None:
    """Remove a model (tests register their own and remove them)."""
    MODELS.pop(name, None)


def names() -> tuple[str, ...]:
    """The registered model names, in registration order."""
    return tuple(MODELS)


def get(name: str) -> TargetModel:
    """The model called ``name``; ValueError naming ``TargetParams.model`` and the registered names."""
    if not isinstance(name, str) or name not in MODELS:
        raise ValueError(f"TargetParams.model = {name!r} must be one of {names()}")
    return MODELS[name]


# --------------------------------------------------------------------------- the built-in models
def _hold(rng, target, frame_rate, x, data):
    """The constant-velocity segment: no turn, the start's speed held, for ever (no draw)."""
    return FOREVER, 0.0, x[SPEED]


def _manoeuvre(rng, target, frame_rate, x, data):
    """A manoeuvre segment, :func:`uavtrack_env.dynamics.maneuver_segment` (three draws)."""
    return maneuver_segment(rng, target, frame_rate)


CONSTANT_VELOCITY = register(
    TargetModel(
        name="constant_velocity",
        params=(),
        first=_hold,
        doc="the paper's: heading and speed fixed for the episode",
    )
)
MANEUVERING = register(
    TargetModel(
        name="maneuvering",
        params=("turn_rate_max", "segment_min_s", "segment_max_s", "tau_speed"),
        first=_manoeuvre,
        next=_manoeuvre,
        speed_lag=True,
        doc="piecewise-constant turn rate and commanded speed, in segments of random length",
    )
)
