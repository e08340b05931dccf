"""The tuned supervised law (``supervised_gl_sliding_tuned``, once ``turnback``), found by policy search.

Its parameters are those of :class:`baselines.supervised_clock.SupervisedGLSlidingClock`.

:mod:`baselines.supervised_clock` gives the supervised law a clock and the rule "end REPOSITION when
``T - t < a + b r_hat / V_g``" (the hand-set ``a = 0, b = 1`` is the baseline
``supervised_gl_sliding_clock``), GL_sliding's setpoints in TRACK (a deviated pursuit; hand-set at
the privileged planner's 20 deg: ``supervised_gl_sliding_deviated``) and the supervisor's own
parameters. Here ``theta`` (those of :data:`SPACE`) is learned per env id by the
cross-entropy method on the benchmark's own metric over training episodes
(:mod:`agents.search.policysearch`); the learned values are in :data:`PRETRAINED`
(``agents/pretrained/tuned_law.json``, keyed by env id, with the search's options), the model card
beside it. A search's own output file has the same format: ``load_theta(env_id, <file>)`` and
``SupervisedGLSlidingClock(env, **policy_kwargs(record["theta"]))`` fly it (a factory of your own for
``evaluate.py --policies name=yourmodule:factory``).

Run it in the harness as a factory (an agent, paired against the baselines)::

    python evaluate.py --policies supervised_gl_sliding_tuned supervised_gl_sliding_clock \\
        --env-ids UAVTrack-Persistent-Maneuver-v0
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import gymnasium as gym

from baselines.supervised_clock import DEVIATED_ETA_REF_DEG, HAND_A, HAND_B, SupervisedGLSlidingClock
from baselines.supervisor import SupervisorParams

from .safeio import read_json


@dataclass(frozen=True)
class Dim:
    """One searched parameter: its range and the search's initial mean and spread (its units)."""

    lo: float
    hi: float
    mean: float
    std: float
    help: str


_HAND = SupervisorParams()  # the search starts at supervised_gl_sliding_deviated, the hand-set values
SPACE = {
    "a": Dim(
        0.0,
        60.0,
        HAND_A,
        10.0,
        "[s] the turn-back rule's constant: end REPOSITION when T - t < a + b r_hat / V_g",
    ),
    "b": Dim(0.0, 3.0, HAND_B, 0.3, "the turn-back rule's weight on the approach time r_hat / V_g"),
    "eta_ref_deg": Dim(
        -28.0,
        28.0,
        DEVIATED_ETA_REF_DEG,
        5.0,
        "[deg] GL_sliding's azimuth setpoint in TRACK (deviated pursuit)",
    ),
    "xi_ref_deg": Dim(-15.0, 15.0, 0.0, 3.0, "[deg] GL_sliding's setpoint of xi - gamma in TRACK"),
    "standoff": Dim(200.0, 1500.0, _HAND.standoff, 150.0, "[m] how far behind the target REPOSITION goes"),
    "cruise_altitude": Dim(45.0, 250.0, _HAND.cruise_altitude, 15.0, "[m] REPOSITION's altitude"),
    "break_margin_deg": Dim(
        0.0, 10.0, _HAND.break_margin_deg, 1.5, "[deg] BREAK-OFF's margin to the deepest depression held"
    ),
    "climb_deg": Dim(5.0, 45.0, _HAND.climb_deg, 5.0, "[deg] BREAK-OFF's climb angle"),
    "view_margin_deg": Dim(0.0, 15.0, _HAND.view_margin_deg, 2.0, "[deg] REACQUIRE keeps the track this far in view"),
    "k_heading": Dim(0.2, 3.0, _HAND.k_heading, 0.3, "[1/s] course rate per rad of bearing error outside TRACK"),
    "tracker_q": Dim(0.05, 10.0, _HAND.tracker_q, 1.0, "[m^2/s^3] the target tracker's CWNA density"),
}
"""The searchable parameters of :class:`~baselines.supervised_clock.SupervisedGLSlidingClock` (name ->
:class:`Dim`); the initial means are ``supervised_gl_sliding_deviated``'s values (``xi_ref_deg`` 0)."""


def policy_kwargs(theta: dict) -> dict:
    """``theta`` (names of :data:`SPACE`) as keyword arguments of
    :class:`~baselines.supervised_clock.SupervisedGLSlidingClock`."""
    unknown = set(theta) - set(SPACE)
    if unknown:
        raise ValueError(f"theta: unknown parameters {sorted(unknown)} (known: {list(SPACE)})")
    kw = {k: float(v) for k, v in theta.items() if not k.endswith("_ref_deg")}
    kw.update({k[: -len("_deg")]: math.radians(float(v)) for k, v in theta.items() if k.endswith("_ref_deg")})
    kw.setdefault("a", HAND_A)  # the rule is on: the hand-set values where not searched
    kw.setdefault("b", HAND_B)
    return kw


PRETRAINED = os.path.join(os.path.dirname(os.path.dirname(__file__)), "pretrained", "tuned_law.json")
"""The learned ``theta`` per env id, with how it was found (:mod:`agents.search.policysearch`)."""


def load_theta(env_id: str | None, path: str = PRETRAINED) -> dict:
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


def pretrained(env: gym.Env) -> SupervisedGLSlidingClock:
    """The harness factory: the learned parameters of ``env``'s id (``agents/pretrained/tuned_law.json``)."""
    spec = getattr(env, "spec", None)
    env_id = spec.id if spec is not None else None
    return SupervisedGLSlidingClock(env, **policy_kwargs(load_theta(env_id)["theta"]))
