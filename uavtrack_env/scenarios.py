"""Initial-state samplers: the paper's start and the randomised start."""

from __future__ import annotations

import math

import numpy as np

from .dynamics import CHI, GAMMA, N_STATE, PD, PE, PHI, PN, TD, TE, TH, TN, TV, VG
from .params import EnvConfig


def initial_state(config: EnvConfig, rng: np.random.Generator) -> np.ndarray:
    """One joint initial state (12,) drawn from the geometry stream ``rng``.

    ``kind="paper"`` (ERRATA defaults): UAV at (0, 500) m, altitude 100 m
    (``p_d = -100``), chi0 = -90 deg, gamma0 = phi0 = 0; target at (100, 0) m on the
    ground heading North at 10 m/s. No draw is made.

    ``kind="random"``: horizontal range, altitude, UAV course, relative bearing eta0
    of the target, target heading and speed, each uniform in its range, in that order.
    """
    sc, ac, tp = config.scenario, config.aircraft, config.target
    s = np.zeros(N_STATE)
    s[VG] = ac.V_g
    s[GAMMA] = 0.0
    s[PHI] = 0.0
    if sc.kind == "paper":
        s[PN], s[PE] = sc.paper_uav_ne
        s[PD] = -sc.paper_altitude
        s[CHI] = math.radians(sc.paper_chi0_deg)
        s[TN], s[TE] = sc.paper_target_ne
        s[TH] = math.radians(sc.paper_target_heading_deg)
        s[TV] = sc.paper_target_speed
        return s
    d_h = rng.uniform(sc.range_min, sc.range_max)
    alt = rng.uniform(sc.altitude_min, sc.altitude_max)
    chi0 = rng.uniform(-math.pi, math.pi)
    eta0 = rng.uniform(-1.0, 1.0) * math.radians(sc.eta0_max_deg)
    heading = rng.uniform(-math.pi, math.pi)
    speed = rng.uniform(tp.speed_min, tp.speed_max)
    s[PD] = -alt
    s[CHI] = chi0
    s[TN] = d_h * math.cos(chi0 + eta0)
    s[TE] = d_h * math.sin(chi0 + eta0)
    s[TD] = 0.0
    s[TH] = heading
    s[TV] = speed
    return s
