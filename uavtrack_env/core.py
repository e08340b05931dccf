"""The batched simulation shared by :class:`UAVTrackEnv` (N = 1) and the vector env.

One step, for N environments at once (DESIGN.md data flow)::

    action -> validate, clip -> target inputs from the target stream
           -> RK4 over the frame (UAV + target truth, NED)
           -> geometry (r, eta, xi, rho) -> camera projection, in-view test
           -> sensor model (noise, missed detection, delay) from the noise stream
           -> observation, reward terms, end code

Random streams, per environment: each episode draws one 63-bit episode seed from the
env's ``np_random`` and spawns three independent generators from it: ``geometry``
(initial state), ``target`` (manoeuvres) and ``noise`` (pixel noise and missed
detections, drawn in fixed blocks whatever the target's visibility). The target's path
and the noise sequence therefore depend on the seed alone, never on the actions.

Two back ends run the same step. :func:`_step_rows` and :func:`_sense_rows` compose the
elementwise physics kernels (``*_e`` in :mod:`dynamics`, :mod:`geometry`,
:mod:`camera`, :mod:`task`); ``rows`` is an index array on the numpy back end (all envs
at once, broadcasting) and one env index on the compiled back end
(:mod:`uavtrack_env._numba` compiles these very functions and loops over the envs).
The compiled back end splits the step into :func:`_advance_rows` (the RK4 frame, a SIMD
loop over the envs) and :func:`_finish_rows` (sensing, reward, end code).
The back end is numba when it is installed, numpy otherwise or with the environment
variable ``UAVTRACK_NO_NUMBA=1``; both give the same numbers (to rounding).

The random draws (``numpy.random.Generator``) stay in Python: they happen at reset,
once per manoeuvre segment and once per :data:`NOISE_BLOCK` frames per env.
"""

from __future__ import annotations

import os

import numpy as np

from . import camera, dynamics, geometry, scenarios, task
from ._ops import clip, where
from .dynamics import CHI, GAMMA, PD, PHI, TV, VG
from .params import EnvConfig

NOISE_BLOCK = 64
"""Frames of sensor-noise draws made at once from an env's noise stream."""
_MAX_RESAMPLE = 100
_INT_MAX = np.iinfo(np.int64).max

# columns of BatchCore.fs (per-env floats)
W0, W1, LAST_X, LAST_Y, SINCE, LA0, LA1, REWARD, T_TRACK, T_EFFORT, T_END = range(11)
RANGE, ETA, XI, RHO, EPS_X, EPS_Y, VISIBLE, CERR = range(11, 19)
N_F = 19
# columns of BatchCore.ints (per-env integers)
SEG, FRAME, LOST, CURSOR, CODE, NEED = range(6)
N_I = 6
# entries of BatchCore.P (parameters)
(
    P_ALPHA, P_G, P_GMAX, P_TAU, P_DT, P_SUB, P_PHIMAX, P_GDMAX, P_F, P_M, P_HALF, P_SIGMA, P_PMISS,
    P_FLOOR, P_MINR, P_LOSTF, P_MAXF, P_WVIEW, P_WCF, P_WEFF, P_PCRASH, P_POVER, P_PLOST, P_MNT,
) = range(24)  # fmt: skip
N_P = P_MNT + 9

TRUTH_KEYS = {"range": RANGE, "eta": ETA, "xi": XI, "rho": RHO, "eps_x": EPS_X, "eps_y": EPS_Y, "centre_error": CERR}


def _as_actions(actions, n, single=False):
    """The actions as a C-contiguous float64 array (n, 2), or ValueError on a wrong type or shape.

    ``single``: ``actions`` is one env's action, shape (2,) (returned as (1, 2)). NaN/inf are
    rejected, and finite values clipped to the bounds (Gymnasium Box convention, as
    ``ClipAction`` does), by the step itself.
    """
    try:
        a = np.ascontiguousarray(actions, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"action must be finite numbers (phi_c, gamma_dot), got {actions!r}") from None
    want = (2,) if single else (n, 2)
    if a.shape != want:
        raise ValueError(f"action must have shape {want}, got {np.shape(actions)}")
    return a.reshape(1, 2) if single else a


def _raise_not_finite(actions):
    raise ValueError(f"action must be finite, got {np.asarray(actions).tolist()}")


# ---------------------------------------------------------------------- the step, once
# Arrays are component-first: s (12, N), fs (N_F, N), ints (N_I, N), obs (OBS_DIM, N),
# buf (k+1, 3, N); noise is env-major, (N, NOISE_BLOCK, 3), so that one env's draws of a
# frame share a cache line. ``r`` is an env index (compiled back end), or a slice or an
# int array of env indices (numpy); ``ri`` is the same as indices.


def _state(s, r):
    """The component-first joint state of envs ``r``: a 12-tuple of ``s[k][r]``.

    ``s`` is the (12, N) array, or (compiled SIMD loop) a tuple of its 12 rows.
    """
    return (
        s[0][r], s[1][r], s[2][r], s[3][r], s[4][r], s[5][r],
        s[6][r], s[7][r], s[8][r], s[9][r], s[10][r], s[11][r],
    )  # fmt: skip


def _store_state(s, r, x):
    s[0][r], s[1][r], s[2][r], s[3][r], s[4][r], s[5][r] = x[0], x[1], x[2], x[3], x[4], x[5]
    s[6][r], s[7][r], s[8][r], s[9][r], s[10][r], s[11][r] = x[6], x[7], x[8], x[9], x[10], x[11]


def _mount(P):
    m = P_MNT
    return (P[m], P[m + 1], P[m + 2], P[m + 3], P[m + 4], P[m + 5], P[m + 6], P[m + 7], P[m + 8])


def _view_rows(r, s, P):
    """Is the target in view of envs ``r`` (start-state check)."""
    x = _state(s, r)
    d1, d2, d3 = geometry.relative_v1_e(x)
    ex, ey, z = camera.project_e(d1, d2, d3, x[GAMMA], x[PHI], P[P_F], _mount(P))
    return camera.in_view(ex, ey, z, P[P_M])


def _sense_rows(r, ri, reset, s, fs, ints, buf, noise, obs, P):
    """Geometry, projection, sensor model, delay and observation for envs ``r`` (``ri`` as indices)."""
    x = _state(s, r)
    d1, d2, d3 = geometry.relative_v1_e(x)
    rng, eta, xi = geometry.spherical_e(d1, d2, d3)
    ex, ey, z = camera.project_e(d1, d2, d3, x[GAMMA], x[PHI], P[P_F], _mount(P))
    visible = camera.in_view(ex, ey, z, P[P_M])
    # sensor noise from each env's own stream, one frame of its block per step
    cur = ints[CURSOR, r]
    zx, zy, det = camera.measure_e(
        ex, ey, visible, noise[ri, cur, 0], noise[ri, cur, 1], noise[ri, cur, 2], P[P_SIGMA], P[P_PMISS]
    )
    ints[CURSOR, r] = cur + 1
    detf = 1.0 * det
    # frame delay: ring buffer of the last k+1 measurements (z_x, z_y, detected).
    # The reset frame's detection is the hand-over from acquisition (paper Fig. 1): it is
    # reported at once; frames 1..k then bring no fresh detection (the buffer is primed
    # with flag 0), and from frame k+1 on frame t reports the measurement of frame t-k.
    k = buf.shape[0] - 1
    if k > 0:
        frame = ints[FRAME, r]
        if reset:
            for m in range(k + 1):
                buf[m, 0, ri] = zx
                buf[m, 1, ri] = zy
                buf[m, 2, ri] = 0.0
        else:
            slot = frame % (k + 1)
            buf[slot, 0, ri] = zx
            buf[slot, 1, ri] = zy
            buf[slot, 2, ri] = detf
            old = (frame - k) % (k + 1)
            zx = buf[old, 0, ri]
            zy = buf[old, 1, ri]
            detf = buf[old, 2, ri]
    det_obs = detf > 0.5
    last_x = where(det_obs, zx, fs[LAST_X, r])
    last_y = where(det_obs, zy, fs[LAST_Y, r])
    since = where(det_obs | reset, 0.0, fs[SINCE, r] + P[P_DT])
    fs[LAST_X, r] = last_x
    fs[LAST_Y, r] = last_y
    fs[SINCE, r] = since
    o = task.observation_e(last_x, last_y, det_obs, since, x[PHI], x[GAMMA], x[VG], -x[PD], P[P_HALF])
    for j in range(task.OBS_DIM):
        obs[j, r] = o[j]
    fs[RANGE, r] = rng
    fs[ETA, r] = eta
    fs[XI, r] = xi
    fs[RHO, r] = geometry.rho_e(x[VG], rng)
    fs[EPS_X, r] = ex
    fs[EPS_Y, r] = ey
    fs[VISIBLE, r] = 1.0 * visible
    fs[CERR, r] = task.centre_error(ex, ey, P[P_HALF])


def _step_rows(r, ri, U, s, fs, ints, buf, noise, obs, P):
    """Advance envs ``r`` one frame with the (finite) actions ``U[:, r]``; flag the next draws."""
    _advance_rows(r, U, s, fs, ints, P, int(P[P_SUB]))
    _finish_rows(r, ri, s, fs, ints, buf, noise, obs, P)


def _advance_rows(r, U, s, fs, ints, P, substeps):
    """First half of :func:`_step_rows`: clip the actions, integrate the truth over the frame.

    ``U`` is component-first (2, N). Arrays are indexed ``a[k][r]``, so that the compiled
    driver can pass tuples of rows instead and run this as one SIMD loop over the envs.
    """
    u0 = clip(U[0][r], -P[P_PHIMAX], P[P_PHIMAX])
    u1 = clip(U[1][r], -P[P_GDMAX], P[P_GDMAX])
    fs[LA0][r] = u0
    fs[LA1][r] = u1
    ints[SEG][r] = ints[SEG][r] - 1
    x = dynamics.integrate_frame_e(
        _state(s, r), u0, u1, fs[W0][r], fs[W1][r],
        P[P_DT], substeps, P[P_ALPHA], P[P_G], P[P_GMAX], P[P_TAU],
    )  # fmt: skip
    _store_state(s, r, x)
    ints[FRAME][r] = ints[FRAME][r] + 1


def _finish_rows(r, ri, s, fs, ints, buf, noise, obs, P):
    """Second half of :func:`_step_rows`: sensing, observation, end code and reward terms."""
    frame = ints[FRAME, r]
    u0 = fs[LA0, r]
    u1 = fs[LA1, r]
    _sense_rows(r, ri, False, s, fs, ints, buf, noise, obs, P)
    visible = fs[VISIBLE, r] > 0.5
    lost = where(visible, 0, ints[LOST, r] + 1)
    ints[LOST, r] = lost
    code = task.end_code_e(-s[PD, r], fs[RANGE, r], lost, frame, P[P_FLOOR], P[P_MINR], P[P_LOSTF], P[P_MAXF])
    track, effort, end = task.reward_terms_e(
        visible, fs[CERR, r], u0, u1, code, P[P_WVIEW], P[P_WCF], P[P_WEFF],
        P[P_PCRASH], P[P_POVER], P[P_PLOST], P[P_PHIMAX], P[P_GDMAX],
    )  # fmt: skip
    fs[T_TRACK, r] = track
    fs[T_EFFORT, r] = effort
    fs[T_END, r] = end
    fs[REWARD, r] = track + effort + end
    ints[CODE, r] = code
    ints[NEED, r] = 1 * ((ints[CURSOR, r] >= NOISE_BLOCK) | (ints[SEG, r] <= 0))


class _NumpyKernels:
    """The numpy back end: the composition above on all envs at once."""

    name = "numpy"

    @staticmethod
    def step_all(U, s, fs, ints, buf, noise, obs, P):
        if not np.all(np.isfinite(U)):
            return -1
        _step_rows(slice(None), np.arange(s.shape[1]), U.T, s, fs, ints, buf, noise, obs, P)
        return int(np.count_nonzero(ints[NEED]))

    @staticmethod
    def sense_rows(rows, reset, s, fs, ints, buf, noise, obs, P):
        _sense_rows(rows, rows, reset, s, fs, ints, buf, noise, obs, P)

    @staticmethod
    def view_rows(rows, s, P):
        return np.asarray(_view_rows(rows, s, P), dtype=bool)


def backend(name=None):
    """The step back end: ``"numba"`` (compiled), ``"numpy"`` or None (numba if available).

    ``UAVTRACK_NO_NUMBA=1`` in the environment makes None mean numpy.
    """
    if name is None:
        name = "numpy" if os.environ.get("UAVTRACK_NO_NUMBA", "") not in ("", "0") else "numba"
        if name == "numba":
            try:
                from . import _numba
            except ImportError:
                return _NumpyKernels
            return _numba.Kernels
    if name == "numpy":
        return _NumpyKernels
    if name == "numba":
        from . import _numba  # ImportError if numba is missing

        return _numba.Kernels
    raise ValueError(f"backend = {name!r} must be 'numba', 'numpy' or None")


def _spawn_streams(seed):
    """The geometry, target and noise generators of one episode seed (numpy's reference)."""
    return tuple(np.random.Generator(np.random.PCG64(c)) for c in np.random.SeedSequence(seed).spawn(3))


_M32 = 0xFFFFFFFF
_PCG_MULT = (2549297995355413924 << 64) + 4865540595714422341
_M128 = (1 << 128) - 1


def _spawn_words(seed, out):
    """``SeedSequence(seed).spawn(3)[k].generate_state(8, uint32)`` into ``out`` (3, 8) int64.

    numpy's SeedSequence hash (``numpy/random/bit_generator.pyx``: hashmix, mix, pool of
    4 words, spawn key ``(k,)``) on one 63-bit ``seed``, in int64 arithmetic masked to 32
    bits so that numba compiles it. Tested equal to numpy for thousands of seeds.
    """
    run = np.zeros(5, dtype=np.int64)
    x = seed
    for i in range(2):
        run[i] = x & _M32
        x = x >> 32
    h = 0x43B0D7E5
    pool = np.zeros(4, dtype=np.int64)
    for i in range(4):
        v = run[i] ^ h
        h = (h * 0x931E8875) & _M32
        v = (v * h) & _M32
        pool[i] = v ^ (v >> 16)
    for src in range(4):
        for dst in range(4):
            if src != dst:
                v = pool[src] ^ h
                h = (h * 0x931E8875) & _M32
                v = (v * h) & _M32
                v = v ^ (v >> 16)
                m = (0xCA01F9DD * pool[dst] - 0x4973F715 * v) & _M32
                pool[dst] = m ^ (m >> 16)
    for k in range(3):
        hk = h
        p = pool.copy()
        for dst in range(4):
            v = k ^ hk
            hk = (hk * 0x931E8875) & _M32
            v = (v * hk) & _M32
            v = v ^ (v >> 16)
            m = (0xCA01F9DD * p[dst] - 0x4973F715 * v) & _M32
            p[dst] = m ^ (m >> 16)
        hb = 0x8B51F9DD
        for i in range(8):
            v = p[i % 4] ^ hb
            hb = (hb * 0x58F38DED) & _M32
            v = (v * hb) & _M32
            out[k, i] = v ^ (v >> 16)
    return out


def _set_streams(gens, words):
    """Seed three PCG64 generators from :func:`_spawn_words` (``pcg64_set_seed``), in place."""
    for g, w in zip(gens, words.tolist(), strict=True):
        initstate = (w[1] << 96) | (w[0] << 64) | (w[3] << 32) | w[2]
        initseq = (w[5] << 96) | (w[4] << 64) | (w[7] << 32) | w[6]
        inc = ((initseq << 1) | 1) & _M128
        state = ((inc + initstate) * _PCG_MULT + inc) & _M128
        g.bit_generator.state = {
            "bit_generator": "PCG64",
            "state": {"state": state, "inc": inc},
            "has_uint32": 0,
            "uinteger": 0,
        }
    return gens


class BatchCore:
    """State and step of N environments (see the module docstring).

    Parameters
    ----------
    config : EnvConfig
    n : int
        Number of environments.
    backend_name : {"numba", "numpy", None}
        The step implementation (None: numba when installed, see :func:`backend`).
    """

    def __init__(self, config: EnvConfig, n: int, backend_name: str | None = None):
        if not isinstance(config, EnvConfig):
            raise ValueError(f"config must be an EnvConfig, got {type(config).__name__}")
        if int(n) != n or n < 1:
            raise ValueError(f"num_envs = {n!r} must be an integer >= 1")
        self.config = config
        self.n = n = int(n)
        self._kern = backend(backend_name)
        ac, cam, sen, tp, tk = config.aircraft, config.camera, config.sensor, config.target, config.task
        self.phi_max, self.gamma_max, self.gamma_dot_max = ac.phi_max, ac.gamma_max, ac.gamma_dot_max
        self.action_low = np.array([-ac.phi_max, -ac.gamma_dot_max])
        self.action_high = np.array([ac.phi_max, ac.gamma_dot_max])
        self.f, self.M, self.half = cam.f, cam.M, cam.half_width
        self.az, self.el = cam.az, cam.el
        self.dt = cam.dt
        self.max_frames = config.frame_steps
        self.delay = int(sen.delay_frames)
        self.maneuvering = tp.model == "maneuvering"

        P = np.zeros(N_P)
        P[[P_ALPHA, P_G, P_GMAX, P_TAU, P_DT, P_SUB]] = (
            ac.alpha_phi,
            ac.g,
            ac.gamma_max,
            tp.tau_speed,
            cam.dt,
            tk.rk4_substeps,
        )
        P[[P_PHIMAX, P_GDMAX, P_F, P_M, P_HALF]] = ac.phi_max, ac.gamma_dot_max, cam.f, cam.M, cam.half_width
        P[[P_SIGMA, P_PMISS, P_FLOOR, P_MINR, P_LOSTF, P_MAXF]] = (
            sen.sigma_px, sen.p_miss, tk.altitude_floor, tk.min_range, tk.lost_frames, self.max_frames
        )  # fmt: skip
        P[[P_WVIEW, P_WCF, P_WEFF, P_PCRASH, P_POVER, P_PLOST]] = (
            tk.w_view, tk.w_center_frac, tk.w_effort, tk.penalty_crash, tk.penalty_overflight, tk.penalty_lost
        )  # fmt: skip
        P[P_MNT : P_MNT + 9] = camera.mount_e(cam.az, cam.el)
        self.P = P

        # component-first storage (see the composition above); (N, ...) views below
        self.sT = np.zeros((dynamics.N_STATE, n))
        self.fsT = np.zeros((N_F, n))
        self.intsT = np.zeros((N_I, n), dtype=np.int64)
        self.buf = np.zeros((self.delay + 1, 3, n))  # delayed (z_x, z_y, detected)
        self.noise = np.zeros((n, NOISE_BLOCK, 3))  # standard normal x, y; uniform
        self.obsT = np.zeros((task.OBS_DIM, n), dtype=np.float32)
        self.geom_rng = [None] * n
        self.target_rng = [None] * n
        self.noise_rng = [None] * n
        self._words = np.zeros((3, 8), dtype=np.int64)
        self._bind()

    s = property(lambda self: self.sT.T, doc="Joint truth state (N, 12) (a view).")
    fs = property(lambda self: self.fsT.T, doc="Per-env floats (N, N_F) (a view; columns W0 ... CERR).")
    ints = property(lambda self: self.intsT.T, doc="Per-env integers (N, N_I) (a view; columns SEG ... NEED).")
    obs = property(lambda self: self.obsT.T, doc="Observations (N, OBS_DIM) float32 (a view).")
    w = property(lambda self: self.fs[:, W0 : W1 + 1], doc="Target inputs (omega, v_c) (N, 2).")
    last_px = property(lambda self: self.fs[:, LAST_X : LAST_Y + 1], doc="Held detection [px] (N, 2).")
    since_det = property(lambda self: self.fsT[SINCE], doc="Time since the last detection [s] (N,).")
    last_action = property(lambda self: self.fs[:, LA0 : LA1 + 1], doc="Last clipped action (N, 2).")
    seg_left = property(lambda self: self.intsT[SEG], doc="Frames left in the manoeuvre segment (N,).")
    frame = property(lambda self: self.intsT[FRAME], doc="Frames since reset (N,).")
    lost_count = property(lambda self: self.intsT[LOST], doc="Consecutive frames out of view (N,).")
    noise_cursor = property(lambda self: self.intsT[CURSOR], doc="Next frame in the noise block (N,).")
    backend_name = property(lambda self: self._kern.name, doc="The back end in use: 'numba' or 'numpy'.")

    def _args(self):
        return self.sT, self.fsT, self.intsT, self.buf, self.noise, self.obsT, self.P

    def _bind(self):
        """The step driver for this batch size and the argument tuple (no per-step lookups)."""
        step_for = getattr(self._kern, "step_for", None)
        self._step = step_for(self.n) if step_for is not None else self._kern.step_all
        bind = getattr(self._kern, "bind", None)
        self._argt = bind(self._args()) if bind is not None else self._args()

    @property
    def g(self):
        """Latest ground truth of every env, as a dict of arrays (N,) (views, but ``visible``)."""
        out = {k: self.fsT[c] for k, c in TRUTH_KEYS.items()}
        out["visible"] = self.fsT[VISIBLE] > 0.5
        return out

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_kern"] = self._kern.name
        del state["_step"], state["_argt"]
        return state

    def __setstate__(self, state):
        state["_kern"] = backend(state["_kern"])
        self.__dict__.update(state)
        self._bind()

    # ------------------------------------------------------------------ reset
    def reset_envs(self, idx, episode_seeds):
        """Start new episodes in envs ``idx`` (sequence of ints) from ``episode_seeds``."""
        idx = [int(i) for i in idx]
        spawn = getattr(self._kern, "spawn_words", None)
        for i, seed in zip(idx, episode_seeds, strict=True):
            seed = int(seed)
            if spawn is not None and 0 <= seed < 2**63 and self.geom_rng[i] is not None:
                # compiled SeedSequence hash, reusing the env's generator objects (same streams)
                _set_streams((self.geom_rng[i], self.target_rng[i], self.noise_rng[i]), spawn(seed, self._words))
            else:
                self.geom_rng[i], self.target_rng[i], self.noise_rng[i] = _spawn_streams(seed)
        rows = np.asarray(idx, dtype=np.int64)
        # initial states, each redrawn from its own geometry stream until the target is in view
        pending = idx
        for _ in range(_MAX_RESAMPLE):
            for i in pending:
                self.s[i] = scenarios.initial_state(self.config, self.geom_rng[i])
            ok = self._kern.view_rows(np.asarray(pending, dtype=np.int64), self.sT, self.P)
            pending = [i for i, v in zip(pending, ok, strict=True) if not v]
            if not pending:
                break
        else:
            hint = (
                "the paper_* start fields put the target outside the image"
                if self.config.scenario.kind == "paper"
                else "reduce ScenarioParams.eta0_max_deg or the altitude/range ratio"
            )
            raise ValueError(
                f"the scenario parameters never start with the target in view ({_MAX_RESAMPLE} draws): {hint}"
            )
        self.fsT[:, rows] = 0.0
        self.intsT[:, rows] = 0
        for i in idx:
            if self.maneuvering:
                self._new_segment(i)
            else:
                self.fsT[W0, i], self.fsT[W1, i] = 0.0, self.sT[TV, i]
                self.intsT[SEG, i] = _INT_MAX
            self._refill_noise(i)
        self._kern.sense_rows(rows, True, *self._args())

    def _new_segment(self, i):
        frames, omega, v_c = dynamics.maneuver_segment(self.target_rng[i], self.config.target, 1.0 / self.dt)
        self.fsT[W0, i], self.fsT[W1, i] = omega, v_c
        self.intsT[SEG, i] = frames

    def _refill_noise(self, i):
        rng = self.noise_rng[i]
        self.noise[i, :, 0:2] = rng.standard_normal((NOISE_BLOCK, 2))
        self.noise[i, :, 2] = rng.random(NOISE_BLOCK)
        self.intsT[CURSOR, i] = 0

    # ------------------------------------------------------------------ step
    def advance(self, actions):
        """Advance every env one frame; ``actions`` a C-contiguous float64 array (N, 2).

        Finite values are clipped to the bounds; NaN/inf raises ValueError (and nothing
        moves). Results are left in :attr:`obs`, :attr:`fs` and :attr:`ints`.
        """
        need = self._step(actions, *self._argt)
        if need == -2:
            # an angle beyond the compiled sin/cos range (_numba.ANGLE_LIMIT): the numpy step
            need = _NumpyKernels.step_all(actions, *self._args())
        if need < 0:
            _raise_not_finite(actions)
        if need:
            # the next frame needs draws: a manoeuvre segment or a noise block
            ints = self.intsT
            for i in np.flatnonzero(ints[NEED]):
                if self.maneuvering and ints[SEG, i] <= 0:
                    self._new_segment(i)
                if ints[CURSOR, i] >= NOISE_BLOCK:
                    self._refill_noise(i)

    def step(self, actions):
        """Advance every env one frame with ``actions`` (N, 2) (validated and clipped).

        Returns (obs, reward, terminated, truncated, end_code, terms) with ``terms`` the
        reward terms (track, effort, end). ``obs`` is the core's own buffer.
        """
        self.advance(_as_actions(actions, self.n))
        code = self.intsT[CODE].copy()
        terms = (self.fsT[T_TRACK].copy(), self.fsT[T_EFFORT].copy(), self.fsT[T_END].copy())
        terminated = (code > 0) & (code != task.TIME_LIMIT)
        truncated = code == task.TIME_LIMIT
        return self.obs, self.fsT[REWARD].copy(), terminated, truncated, code, terms

    # ------------------------------------------------------------------ truth
    def truth_batch(self):
        """Ground truth of every env as a dict of arrays with a leading env axis (copies): the
        keys of the single env's ``info`` (:meth:`UAVTrackEnv._info` builds the same for N = 1
        without the batch copies; the vector-env tests check that the two agree)."""
        s, f = self.sT, self.fsT
        return {
            "uav_ned": s[0:3].T.copy(),
            "uav_attitude": s[[PHI, GAMMA, CHI]].T.copy(),
            "target_ned": s[7:10].T.copy(),
            "range": f[RANGE].copy(),
            "rho": f[RHO].copy(),
            "eta": f[ETA].copy(),
            "xi": f[XI].copy(),
            "pixel_true": f[[EPS_X, EPS_Y]].T.copy(),
            "visible": f[VISIBLE] > 0.5,
            "time": self.intsT[FRAME] * self.dt,
            "detected": self.obsT[2] > 0.5,
        }

    def reward_terms_batch(self):
        """The last step's reward terms of every env, as arrays (copies)."""
        f = self.fsT
        return {"track": f[T_TRACK].copy(), "effort": f[T_EFFORT].copy(), "end": f[T_END].copy()}
