"""Keyword overrides of an :class:`~uavtrack_env.params.EnvConfig`: :func:`make_config` and its error.

``gym.make(env_id, sigma_px=2.0, camera={"fov_deg": 90})``: a keyword is a whole section of the
config (a params object or a dict of its fields) or one field that exists in exactly one section.
Anything else is an :class:`UnknownParameterError` naming the keyword and what is allowed.
"""

from __future__ import annotations

import difflib
from dataclasses import fields, replace
from typing import Any

from .params import SECTIONS, EnvConfig


class UnknownParameterError(TypeError, ValueError):
    """An environment keyword that is no parameter (``gym.make("UAVTrack-v0", frameskip=4)``).

    A ``TypeError``, as Python raises for an unexpected keyword argument (clients such as TorchRL's
    ``GymEnv`` probe optional keywords and catch it), and a ``ValueError``, as every other bad
    environment parameter, so ``except ValueError`` keeps working. The message names the keyword and
    what is allowed.
    """


def _allowed(group: str | None = None) -> str:
    if group is not None:
        names = sorted(f.name for f in fields(SECTIONS[group]))
        return f"{SECTIONS[group].__name__}'s fields are {', '.join(names)}"
    names = sorted(f.name for cls in SECTIONS.values() for f in fields(cls))
    return (
        f"allowed are a sub-config ({', '.join(SECTIONS)}: a params object or a dict of its fields) "
        f"or one field of them: {', '.join(names)}"
    )


def _unknown(key: str, group: str | None = None) -> UnknownParameterError:
    pool = (
        [f.name for f in fields(SECTIONS[group])]
        if group is not None
        else [*SECTIONS, *(f.name for cls in SECTIONS.values() for f in fields(cls))]
    )
    close = difflib.get_close_matches(key, pool, n=3)
    hint = f"; did you mean {' or '.join(map(repr, close))}?" if close else ""
    if group is not None:
        return UnknownParameterError(f"unknown {SECTIONS[group].__name__} field {key!r}{hint}; {_allowed(group)}")
    # Python's own wording too: clients match it (TorchRL's GymEnv retries without its frameskip=)
    return UnknownParameterError(
        f"unknown environment parameter {key!r} (unexpected keyword argument {key!r}){hint}; {_allowed()}"
    )


def make_config(config: EnvConfig | None = None, **overrides: Any) -> EnvConfig:
    """Build an :class:`EnvConfig` from ``config`` and keyword overrides.

    Overrides are either whole sub-configs (``camera=CameraParams(...)``), dicts of
    fields for a sub-config (``camera={"fov_deg": 90}``), or dotted-free flat field
    names that exist in exactly one sub-config (``sigma_px=2.0``). A name that is none of
    these raises :class:`UnknownParameterError` (a ``TypeError`` and a ``ValueError``).
    """
    config = config if config is not None else EnvConfig()
    groups: dict[str, dict] = {}
    for key, value in overrides.items():
        if key in SECTIONS:
            if isinstance(value, dict):
                groups.setdefault(key, {}).update(value)
            elif isinstance(value, SECTIONS[key]):
                section: dict[str, Any] = {key: value}
                config = replace(config, **section)
            else:
                raise ValueError(f"{key} must be a {SECTIONS[key].__name__} or a dict, got {value!r}")
            continue
        owners = [g for g, cls in SECTIONS.items() if key in {f.name for f in fields(cls)}]
        if len(owners) != 1:
            raise _unknown(key)
        groups.setdefault(owners[0], {})[key] = value
    for g, changes in groups.items():
        names = {f.name for f in fields(SECTIONS[g])}
        for key in changes:
            if key not in names:
                raise _unknown(key, g)
        config = replace(config, **{g: getattr(config, g).replace(**changes)})
    return config
