"""The per-env state and outputs of a batch, named once.

:class:`~uavtrack_env.core.BatchCore` keeps N environments in a few component-first
arrays; this module is the one description of what their rows hold. Everything else is
derived from the tables below: the row indices the kernels use (:class:`F`, :class:`I`,
:class:`P`), the reward-term names, the truth keys and the ``info`` dict of every front
end (:func:`info_batch`, :func:`info_single`).

========  ============  ==========================================================
array     shape         rows
========  ============  ==========================================================
``sT``    (12, N)       the joint truth state (:mod:`uavtrack_env.dynamics`)
``fsT``   (len(F), N)   per-env floats, :data:`FLOAT_COLUMNS`
``intsT`` (len(I), N)   per-env integers, :data:`INT_COLUMNS`
``obsT``  (OBS_DIM, N)  the observation (:mod:`uavtrack_env.task`)
``P``     (len(P),)     the parameters, :data:`PARAMS` (read from the EnvConfig)
========  ============  ==========================================================

Recipe, adding a reward term (or an info key):

1. one :class:`Column` of kind ``"reward"`` in :data:`FLOAT_COLUMNS` (an info key: one
   :class:`InfoKey` in :data:`INFO_KEYS`; a new parameter: one entry in :data:`PARAMS`);
2. the kernel that computes it (:func:`uavtrack_env.task.reward_terms_e` returns the terms
   in the order of :data:`REWARD_TERMS`; the step stores them and sums the reward);
3. the env docstring's reward table and ``docs/``; a test of its value.

The index enums are ``IntEnum`` so that numpy indexes with them and numba compiles them
as constants.
"""

from __future__ import annotations

import enum
import operator
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, TypeVar

import numpy as np

from . import camera, wind
from .dynamics import CHI, GAMMA, PD, PE, PHI, PN, TD, TE, TN
from .params import EnvConfig


class CoreArrays(Protocol):
    """What the info builders read of a :class:`~uavtrack_env.core.BatchCore` (typed structurally: the core
    imports this module, so naming the class here would close an import cycle)."""

    sT: np.ndarray
    fsT: np.ndarray
    obsT: np.ndarray
    intsT: np.ndarray
    dt: float


@dataclass(frozen=True)
class Column:
    """One row of a per-env array: ``kind`` is ``"input"`` (held over the frame),
    ``"memory"`` (carried between frames), ``"reward"`` (a reward term of the last
    step), ``"output"`` (the reward), ``"truth"`` (ground truth of the latest frame) or
    ``"counter"``."""

    name: str
    kind: str
    doc: str


FLOAT_COLUMNS = (
    Column("w0", "input", "target turn-rate input omega [rad/s]"),
    Column("w1", "input", "target commanded speed v_c [m/s]"),
    Column("last_x", "memory", "eps_x of the latest observed detection [px]"),
    Column("last_y", "memory", "eps_y of the latest observed detection [px]"),
    Column("since", "memory", "time since that detection (or the episode start) [s]"),
    Column("la0", "memory", "last clipped roll command phi^c [rad]"),
    Column("la1", "memory", "last clipped flight-path-angle rate [rad/s]"),
    Column("reward", "output", "the last step's reward: the sum of the reward terms"),
    Column(
        "track",
        "reward",
        "w_view [seen] (1 - w_center_frac min(e, 1)); seen = detectable if track_detectable else visible",
    ),
    Column("effort", "reward", "-w_effort/2 ((phi^c/phi_max)^2 + (gamma_dot/gamma_dot_max)^2)"),
    Column("end", "reward", "minus the penalty of the end reason, on the last step"),
    Column("range", "truth", "range r from the UAV to the target [m]"),
    Column("eta", "truth", "target azimuth in the vehicle-1 frame [rad]"),
    Column("xi", "truth", "target elevation, positive up [rad]"),
    Column("rho", "truth", "V_g / r [1/s]"),
    Column("eps_x", "truth", "true (noise-free) pixel, right + [px]"),
    Column("eps_y", "truth", "true (noise-free) pixel, down + [px]"),
    Column("visible", "truth", "1 if the target is in the image (in front of the camera)"),
    Column("cerr", "truth", "true distance of the pixel from the centre over M/2"),
    Column("fix_n", "memory", "geolocated ground position of the latest observed detection, north [m]"),
    Column("fix_e", "memory", "geolocated ground position of the latest observed detection, east [m]"),
    Column("band", "reward", "-w_band clip(1 - d / band_margin, 0, 1)^2, d the distance to the nearer band edge"),
    Column("detectable", "truth", "1 if the target is detectable: in the image and within detection_range (the score)"),
    Column("wind_n", "input", "wind over the frame, north [m/s] (steady + gust; uavtrack_env.wind)"),
    Column("wind_e", "input", "wind over the frame, east [m/s]"),
    Column("wind_d", "input", "wind over the frame, down [m/s]"),
    Column("ws_n", "memory", "the episode's steady wind, north [m/s]"),
    Column("ws_e", "memory", "the episode's steady wind, east [m/s]"),
    Column("ws_d", "memory", "the steady wind's down component (0) [m/s]"),
    Column(
        "wdir_c", "memory", "cos of the direction the steady wind blows towards (drawn at every reset: the gusts' axes)"
    ),
    Column("wdir_s", "memory", "sin of that direction"),
    Column("gust0", "memory", "Dryden filter state, u (uavtrack_env.wind.gust_step_e)"),
    Column("gust1", "memory", "Dryden filter state, v z1"),
    Column("gust2", "memory", "Dryden filter state, v z2"),
    Column("gust3", "memory", "Dryden filter state, w z1"),
    Column("gust4", "memory", "Dryden filter state, w z2"),
)
"""Rows of ``BatchCore.fsT``."""

INT_COLUMNS = (
    Column("seg", "counter", "frames left in the target's manoeuvre segment"),
    Column("frame", "counter", "frames since reset"),
    Column("lost", "counter", "consecutive frames with the target out of view"),
    Column("cursor", "counter", "next frame in the env's noise block"),
    Column("code", "output", "end code of the last step (uavtrack_env.task.END_REASONS)"),
    Column("need", "output", "1 if the next frame needs fresh random draws"),
)
"""Rows of ``BatchCore.intsT``."""

if TYPE_CHECKING:
    # The index enums are built by the functional API from the tables (the one list of their names), so mypy
    # sees no members. For the type checker alone, each is declared as an IntEnum whose metaclass answers any
    # attribute with a member of that enum: ``F.RANGE`` is typed ``F`` (an ``int``), a misspelt name is caught by
    # the tests, not by mypy. Spelling the members out a second time (a class body, or a stub) would be a second
    # source of truth; typing the enums ``Any`` would lose ``len(F)``, ``F[name]`` and the int arithmetic.
    _E = TypeVar("_E")

    class _NamedRows(enum.EnumMeta):
        def __getattr__(cls: type[_E], name: str) -> _E: ...

    class F(enum.IntEnum, metaclass=_NamedRows):
        """Row of ``fsT`` by name (``F.RANGE``)."""

    class I(enum.IntEnum, metaclass=_NamedRows):  # noqa: E742
        """Row of ``intsT`` by name (``I.FRAME``)."""

else:
    F = enum.IntEnum("F", [c.name.upper() for c in FLOAT_COLUMNS], start=0)
    """Row of ``fsT`` by name (``F.RANGE``)."""
    I = enum.IntEnum("I", [c.name.upper() for c in INT_COLUMNS], start=0)  # noqa: E741
    """Row of ``intsT`` by name (``I.FRAME``)."""

REWARD_TERMS = tuple(c.name for c in FLOAT_COLUMNS if c.kind == "reward")
"""Reward-term names, in the order :func:`uavtrack_env.task.reward_terms_e` returns them."""
REWARD_ROWS = tuple(int(F[n.upper()]) for n in REWARD_TERMS)
"""Rows of ``fsT`` holding the reward terms (plain ints: numba indexes with them)."""

MOUNT_SIZE = 9
"""Entries of the camera mount rotation R_g^b (row-major) in ``P``."""

PARAMS = (
    (
        ("alpha_phi", "aircraft.alpha_phi"),
        ("g", "aircraft.g"),
        ("gamma_max", "aircraft.gamma_max"),
        ("phi_max", "aircraft.phi_max"),
        ("gamma_dot_max", "aircraft.gamma_dot_max"),
        ("tau_speed", "target.tau_speed"),
        ("dt", "camera.dt"),
        ("f", "camera.f"),
        ("M", "camera.M"),
        ("half_width", "camera.half_width"),
        ("sigma_px", "sensor.sigma_px"),
        ("p_miss", "sensor.p_miss"),
        ("substeps", "task.rk4_substeps"),
        ("altitude_floor", "task.altitude_floor"),
        ("altitude_ceiling", "task.altitude_ceiling"),
        ("detection_range", "sensor.detection_range"),
        ("nav_obs", "sensor.nav_obs"),
        ("min_range", "task.overflight_range"),
        ("lost_frames", "task.lost_frames_limit"),
        ("max_frames", "frame_steps"),
        ("w_view", "task.w_view"),
        ("w_center_frac", "task.w_center_frac"),
        ("w_effort", "task.w_effort"),
        ("penalty_crash", "task.penalty_crash"),
        ("penalty_overflight", "task.penalty_overflight"),
        ("penalty_lost", "task.penalty_lost"),
        ("w_band", "task.w_band"),
        ("band_margin", "task.band_margin"),
        ("track_detectable", "task.track_detectable"),
        ("wind", "wind.enabled"),
    )
    + tuple((f"mount{k}", None) for k in range(MOUNT_SIZE))
    + tuple((n, None) for n in wind.COEFFICIENTS)
)
"""Slots of ``P``: (name, attribute path in :class:`EnvConfig`); the mount entries come
from :func:`uavtrack_env.camera.mount_e`, the gust filters' from :func:`uavtrack_env.wind.coefficients`."""

if TYPE_CHECKING:  # as F and I above

    class P(enum.IntEnum, metaclass=_NamedRows):
        """Slot of ``P`` by name (``P.DT``)."""

else:
    P = enum.IntEnum("P", [name.upper() for name, _ in PARAMS], start=0)
    """Slot of ``P`` by name (``P.DT``)."""


def parameter_vector(config: EnvConfig) -> np.ndarray:
    """The float64 parameter vector ``P`` of ``config`` (slots :data:`PARAMS`)."""
    out = np.zeros(len(P))
    for k, (_, path) in enumerate(PARAMS):
        if path is not None:
            out[k] = float(operator.attrgetter(path)(config))
    out[P.MOUNT0 : P.MOUNT0 + MOUNT_SIZE] = camera.mount_e(config.camera.az, config.camera.el)
    if config.wind.enabled:
        out[P.GU_PHI : P.GU_PHI + len(wind.COEFFICIENTS)] = wind.coefficients(
            config.wind, config.aircraft.V_g, config.camera.dt
        )
    return out


@dataclass(frozen=True)
class InfoKey:
    """One key of the env's ``info``: ``source`` ``"s"`` (rows of the truth state),
    ``"f"`` (rows of :data:`FLOAT_COLUMNS`), ``"obs"`` (an observation entry) or
    ``"time"`` (frames since reset times dt); ``rows`` a tuple (an array per env) or one
    index (a scalar per env); ``kind`` ``float`` or ``bool``."""

    name: str
    source: str
    rows: tuple | int | None
    kind: type
    doc: str


INFO_KEYS = (
    InfoKey("uav_ned", "s", (PN, PE, PD), float, "UAV position, NED [m]"),
    InfoKey(
        "uav_attitude",
        "s",
        (PHI, GAMMA, CHI),
        float,
        "(phi, gamma, chi) [rad]; with wind the body's (phi, gamma_a, psi)",
    ),
    InfoKey("target_ned", "s", (TN, TE, TD), float, "target position, NED [m]"),
    InfoKey("range", "f", F.RANGE, float, "range r [m]"),
    InfoKey("rho", "f", F.RHO, float, "rho = V_g / r [1/s]"),
    InfoKey("eta", "f", F.ETA, float, "target azimuth, vehicle-1 frame [rad]"),
    InfoKey("xi", "f", F.XI, float, "target elevation, positive up [rad]"),
    InfoKey("pixel_true", "f", (F.EPS_X, F.EPS_Y), float, "noise-free pixel (eps_x, eps_y) [px]"),
    InfoKey("visible", "f", F.VISIBLE, bool, "the target is in the image"),
    InfoKey(
        "detectable", "f", F.DETECTABLE, bool, "in the image and within the detection range (the persistent score)"
    ),
    InfoKey("time", "time", None, float, "time since reset [s]"),
    InfoKey("detected", "obs", 2, bool, "the observation carries a fresh detection"),
    InfoKey("wind_ned", "f", (F.WIND_N, F.WIND_E, F.WIND_D), float, "the wind at this frame, NED: steady + gust [m/s]"),
    InfoKey("wind_steady_ned", "f", (F.WS_N, F.WS_E, F.WS_D), float, "the episode's steady wind, NED [m/s]"),
)
"""The ground truth in every step's ``info``, reset included, plus ``reward_terms`` (zeros at reset) and
``end_reason`` (``""`` while the episode runs)."""

TRUTH_KEYS = tuple(k.name for k in INFO_KEYS)


def _index(rows):
    """A row tuple as the cheapest index: a slice when the rows are consecutive (up or down)."""
    if not isinstance(rows, tuple):
        return None if rows is None else int(rows)
    rows = tuple(int(r) for r in rows)
    step = rows[1] - rows[0] if len(rows) > 1 else 1
    if step in (1, -1) and all(b - a == step for a, b in zip(rows, rows[1:], strict=False)):
        stop = rows[-1] + step
        return slice(rows[0], None if stop < 0 else stop, step)
    return list(rows)


_PLAN = tuple((k.name, k.source, _index(k.rows), k.kind is bool) for k in INFO_KEYS)
_TERMS = tuple(zip(REWARD_TERMS, REWARD_ROWS, strict=True))


def info_batch(core: CoreArrays, stepped: bool, rows: Sequence[int] | np.ndarray | None = None) -> dict[str, Any]:
    """The info of envs ``rows`` (default all) of ``core`` as arrays with a leading env
    axis (copies): :data:`INFO_KEYS` (float64 or bool) and ``reward_terms`` (a dict of float64
    arrays: the step's terms if ``stepped``, zeros after a reset). ``end_reason`` is the front
    ends' (it needs the step's end code)."""
    cols = slice(None) if rows is None else np.asarray(rows, dtype=np.int64)
    srcs: dict[str, np.ndarray] = {"s": core.sT, "f": core.fsT, "obs": core.obsT}
    out: dict[str, Any] = {}
    for name, source, idx, is_bool in _PLAN:
        if source == "time":
            v = core.intsT[I.FRAME, cols] * core.dt
        elif isinstance(idx, int):
            v = srcs[source][idx, cols]
        else:
            v = srcs[source][idx][:, cols].T
        out[name] = v > 0.5 if is_bool else np.array(v, dtype=np.float64)
    if stepped:
        out["reward_terms"] = {n: core.fsT[r, cols].copy() for n, r in _TERMS}
    else:
        n_rows = core.fsT[0, cols].shape[0]
        out["reward_terms"] = {n: np.zeros(n_rows) for n, _ in _TERMS}
    return out


_F_SCALARS = tuple((n, i) for n, src, i, b in _PLAN if src == "f" and isinstance(i, int) and not b)
_F_BOOLS = tuple((n, i) for n, src, i, b in _PLAN if src == "f" and isinstance(i, int) and b)
_VECS = tuple((n, src == "s", i) for n, src, i, b in _PLAN if src in ("s", "f") and not isinstance(i, int))
_OBS_KEYS = tuple((n, i, b) for n, src, i, b in _PLAN if src == "obs")
_TIME_KEYS = tuple(n for n, src, i, b in _PLAN if src == "time")
_FRAME = int(I.FRAME)


def info_single(core: CoreArrays, i: int, stepped: bool) -> dict[str, Any]:
    """The info of env ``i`` alone, every key at every step: float64 arrays (views of fresh copies)
    for vector keys, numpy scalars (``np.float64``, ``np.bool_``) otherwise, and ``reward_terms``
    (``np.float64``; zeros after a reset). The single env's hot path: the plan split by kind once,
    at import; scalars indexed one by one (cheaper than ``list`` of the whole column)."""
    s, f = core.sT[:, i].copy(), core.fsT[:, i].copy()
    out = {n: (s[idx] if from_s else f[idx]) for n, from_s, idx in _VECS}
    for n, k in _F_SCALARS:
        out[n] = f[k]
    for n, k in _F_BOOLS:
        out[n] = f[k] > 0.5
    for n in _TIME_KEYS:
        out[n] = np.float64(int(core.intsT[_FRAME, i]) * core.dt)
    obs = core.obsT
    for n, k, is_bool in _OBS_KEYS:
        out[n] = obs[k, i] > 0.5 if is_bool else np.float64(obs[k, i])
    out["reward_terms"] = {n: f[r] for n, r in _TERMS} if stepped else {n: np.float64(0.0) for n, _ in _TERMS}
    return out
