"""The learned supervised law: the parameters of :class:`baselines.turnback.TurnBackPolicy` found by policy search.

:mod:`baselines.turnback` gives the supervised law a clock and the rule "end REPOSITION when
``T - t < a + b r_hat / V_g``" (the hand-set ``a = 0, b = 1`` is the baseline
``supervised_gl_sliding_clock``), GL_sliding's setpoints in TRACK (a deviated pursuit; hand-set at
the privileged planner's 20 deg: ``supervised_gl_sliding_deviated``) and the supervisor's own
parameters. Here ``theta`` (those of :data:`agents.policysearch.SPACE`) is learned per env id by the
cross-entropy method on the benchmark's own metric over training episodes
(:mod:`agents.policysearch`); the learned values are in :data:`PRETRAINED`
(``agents/pretrained/turnback.json``, keyed by env id, with the search's options), the model card
beside it.

Run it in the harness as a factory (an agent, paired against the baselines)::

    python evaluate.py --policies turnback=agents.turnback:pretrained supervised_gl_sliding_clock \\
        --env-ids UAVTrack-Persistent-Maneuver-v0
"""

from __future__ import annotations

import os

from baselines.turnback import SupervisedGLSlidingClock, TurnBackPolicy  # noqa: F401  (re-exported)

from .policysearch import policy_kwargs
from .runfolder import read_json

PRETRAINED = os.path.join(os.path.dirname(__file__), "pretrained", "turnback.json")
"""The learned ``theta`` per env id, with how it was found (:mod:`agents.policysearch`)."""


def load_theta(env_id: str, path: str = PRETRAINED) -> dict:
    """The search record ``{"theta": {...}, "train_frac", ...}`` of ``env_id`` in ``path`` (ValueError naming
    the file if absent)."""
    table = read_json(path, "turn-back rules")
    if env_id not in table:
        raise ValueError(f"{path} has no turn-back rule for {env_id} (it has {sorted(table)})")
    return table[env_id]


def pretrained_env_ids(path: str = PRETRAINED) -> list[str]:
    """The env ids with a learned rule in ``path`` (none if the file is absent)."""
    if not os.path.isfile(path):
        return []
    return sorted(read_json(path, "turn-back rules"))


def pretrained(env) -> TurnBackPolicy:
    """The harness factory: the learned parameters of ``env``'s id (``agents/pretrained/turnback.json``)."""
    env_id = env.spec.id if getattr(env, "spec", None) is not None else None
    return TurnBackPolicy(env, **policy_kwargs(load_theta(env_id)["theta"]))
