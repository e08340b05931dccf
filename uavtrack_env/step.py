"""One step of N environments: the composition of the physics kernels.

::

    action -> clip -> RK4 over the frame (UAV + target truth, NED; target inputs held)
           -> geometry (r, eta, xi, rho) -> camera projection, in-view test
           -> sensor model (noise, missed detection, delay) from the noise block
           -> observation, reward terms, end code

The functions here compose the elementwise kernels of :mod:`dynamics`, :mod:`geometry`,
:mod:`camera` and :mod:`task` on the arrays described in :mod:`uavtrack_env.state`
(component-first: ``s`` (12, N), ``fs`` (len(F), N), ``ints`` (len(I), N), ``obs``
(OBS_ROWS, N), ``buf`` (k+1, 5, N) the delay ring, ``noise`` (N, NOISE_BLOCK, 3) (8 with wind:
the wind stream's five gust draws follow), ``prm``
the parameter vector). ``r`` selects the envs: a slice or index array on the numpy back
end (all envs at once, broadcasting), one env index on the compiled back end
(:mod:`uavtrack_env._numba` compiles these very functions and loops over the envs);
``ri`` is the same selection as indices. Nothing here draws random numbers: the front
end refills the noise block and the manoeuvre segment when ``I.NEED`` asks for it.
"""

from __future__ import annotations

import numpy as np

from . import camera, dynamics, geolocation, geometry, task, wind
from ._ops import Comps, Elem, Mask, Rows, clip, where
from .dynamics import CHI, GAMMA, PD, PE, PHI, PN, VG
from .seeding import NOISE_BLOCK
from .state import REWARD_ROWS, F, I, P

BAD_ACTION = -1
"""Step return code: a NaN/inf action (nothing moved)."""
NOT_FINITE = -3
"""Step return code: a state is not finite after the step (the core raises, naming the env)."""


def state_of(s: np.ndarray, r: Rows) -> tuple[Elem, ...]:
    """The component-first joint state of envs ``r``: a 12-tuple of ``s[k, r]``."""
    return (
        s[0, r], s[1, r], s[2, r], s[3, r], s[4, r], s[5, r],
        s[6, r], s[7, r], s[8, r], s[9, r], s[10, r], s[11, r],
    )  # fmt: skip


def store_state(s: np.ndarray, r: Rows, x: Comps) -> None:
    """Write the 12-tuple ``x`` into envs ``r`` of ``s``."""
    s[0, r], s[1, r], s[2, r], s[3, r], s[4, r], s[5, r] = x[0], x[1], x[2], x[3], x[4], x[5]
    s[6, r], s[7, r], s[8, r], s[9, r], s[10, r], s[11, r] = x[6], x[7], x[8], x[9], x[10], x[11]


def mount_of(prm: np.ndarray) -> tuple[float, ...]:
    """The camera mount R_g^b (9-tuple, row-major) stored in ``prm``."""
    m = P.MOUNT0
    return (
        prm[m], prm[m + 1], prm[m + 2], prm[m + 3], prm[m + 4], prm[m + 5], prm[m + 6], prm[m + 7], prm[m + 8]
    )  # fmt: skip


def view_rows(r: Rows, s: np.ndarray, prm: np.ndarray) -> Mask:
    """Is the target in view of envs ``r`` (the start-state check)."""
    x = state_of(s, r)
    d1, d2, d3 = geometry.relative_v1_e(x)
    ex, ey, z = camera.project_e(d1, d2, d3, x[GAMMA], x[PHI], prm[P.F], mount_of(prm))
    return camera.in_view(ex, ey, z, prm[P.M])


def sense_rows(
    r: Rows,
    ri: int | np.ndarray,
    reset: bool,
    s: np.ndarray,
    fs: np.ndarray,
    ints: np.ndarray,
    buf: np.ndarray,
    noise: np.ndarray,
    obs: np.ndarray,
    prm: np.ndarray,
) -> None:
    """Geometry, projection, sensor model, delay and observation for envs ``r``."""
    x = state_of(s, r)
    d1, d2, d3 = geometry.relative_v1_e(x)
    rng, eta, xi = geometry.spherical_e(d1, d2, d3)
    ex, ey, z = camera.project_e(d1, d2, d3, x[GAMMA], x[PHI], prm[P.F], mount_of(prm))
    visible = camera.in_view(ex, ey, z, prm[P.M])
    detectable = visible & (rng <= prm[P.DETECTION_RANGE])  # the detector's range limit
    # sensor noise from each env's own stream, one frame of its block per step
    cur = ints[I.CURSOR, r]
    zx, zy, det = camera.measure_e(
        ex, ey, detectable, noise[ri, cur, 0], noise[ri, cur, 1], noise[ri, cur, 2], prm[P.SIGMA_PX], prm[P.P_MISS]
    )
    ints[I.CURSOR, r] = cur + 1
    detf = 1.0 * det
    # onboard navigation (nav_obs): the detection's flat-earth geolocation from the attitude,
    # course, altitude and position of the frame it was taken in (NaN where the ray misses)
    gn = 0.0 * zx
    ge = 0.0 * zx
    if prm[P.NAV_OBS] > 0.5:
        gdn, gde, _ = geolocation.geolocate_e(zx, zy, x[PHI], x[GAMMA], x[CHI], -x[PD], prm[P.F], mount_of(prm))
        gn = x[PN] + gdn
        ge = x[PE] + gde
    # frame delay: ring buffer of the last k+1 measurements (z_x, z_y, detected, fix n, fix e).
    # The reset frame's detection is the hand-over from acquisition (paper Fig. 1): it is
    # reported at once; frames 1..k then bring no fresh detection (the buffer is primed
    # with flag 0), and from frame k+1 on frame t reports the measurement of frame t-k.
    k = buf.shape[0] - 1
    if k > 0:
        frame = ints[I.FRAME, r]
        if reset:
            for m in range(k + 1):
                buf[m, 0, ri] = zx
                buf[m, 1, ri] = zy
                buf[m, 2, ri] = 0.0
                buf[m, 3, ri] = gn
                buf[m, 4, ri] = ge
        else:
            slot = frame % (k + 1)
            buf[slot, 0, ri] = zx
            buf[slot, 1, ri] = zy
            buf[slot, 2, ri] = detf
            buf[slot, 3, ri] = gn
            buf[slot, 4, ri] = ge
            old = (frame - k) % (k + 1)
            zx = buf[old, 0, ri]
            zy = buf[old, 1, ri]
            detf = buf[old, 2, ri]
            gn = buf[old, 3, ri]
            ge = buf[old, 4, ri]
    det_obs = detf > 0.5
    # the fix: the latest observed detection whose ray meets the ground; before the first,
    # the aircraft's own position (offset 0)
    new_fix = det_obs & (gn == gn) & (ge == ge)
    fix_n = where(new_fix, gn, where(reset, x[PN], fs[F.FIX_N, r]))
    fix_e = where(new_fix, ge, where(reset, x[PE], fs[F.FIX_E, r]))
    fs[F.FIX_N, r] = fix_n
    fs[F.FIX_E, r] = fix_e
    last_x = where(det_obs, zx, fs[F.LAST_X, r])
    last_y = where(det_obs, zy, fs[F.LAST_Y, r])
    since = where(det_obs | reset, 0.0, fs[F.SINCE, r] + prm[P.DT])
    fs[F.LAST_X, r] = last_x
    fs[F.LAST_Y, r] = last_y
    fs[F.SINCE, r] = since
    # what the INS reports: the ground speed and course; in still air the state's V_g and chi
    V_g, chi = x[VG], x[CHI]
    if prm[P.WIND] > 0.5:  # ERRATA 15: the state holds V_a and psi; the ground velocity is the wind triangle
        vn, ve, vd = wind.ground_velocity_e(x[CHI], x[GAMMA], x[VG], fs[F.WIND_N, r], fs[F.WIND_E, r], fs[F.WIND_D, r])
        V_g = np.sqrt(vn * vn + ve * ve + vd * vd)
        chi = np.arctan2(ve, vn)
    o = task.observation_e(
        last_x, last_y, det_obs, since, x[PHI], x[GAMMA], V_g, -x[PD],
        chi, fix_n - x[PN], fix_e - x[PE], prm[P.HALF_WIDTH],
    )  # fmt: skip
    for j in range(task.OBS_DIM):
        obs[j, r] = o[j]
    if prm[P.WIND] > 0.5:  # air data: airspeed and crab angle psi - chi, wrapped
        j = task.wind_obs_row(prm[P.NAV_OBS])
        crab = x[CHI] - chi
        obs[j, r] = x[VG]
        obs[j + 1, r] = np.arctan2(np.sin(crab), np.cos(crab))
    fs[F.RANGE, r] = rng
    fs[F.ETA, r] = eta
    fs[F.XI, r] = xi
    fs[F.RHO, r] = geometry.rho_e(V_g, rng)
    fs[F.EPS_X, r] = ex
    fs[F.EPS_Y, r] = ey
    fs[F.VISIBLE, r] = 1.0 * visible
    fs[F.DETECTABLE, r] = 1.0 * detectable
    fs[F.CERR, r] = task.centre_error(ex, ey, prm[P.HALF_WIDTH])


def wind_rows(r: Rows, fs: np.ndarray, prm: np.ndarray) -> None:
    """The wind of envs ``r`` from their steady wind and gust states: ``F.WIND_*`` (ERRATA 16)."""
    g = (fs[F.GUST0, r], fs[F.GUST1, r], fs[F.GUST2, r], fs[F.GUST3, r], fs[F.GUST4, r])
    u_g, v_g, w_g = wind.gusts_e(g, prm, P.GU_PHI)
    fs[F.WIND_N, r], fs[F.WIND_E, r], fs[F.WIND_D, r] = wind.total_e(
        fs[F.WS_N, r], fs[F.WS_E, r], fs[F.WDIR_C, r], fs[F.WDIR_S, r], u_g, v_g, w_g
    )


def gust_rows(
    r: Rows, ri: int | np.ndarray, fs: np.ndarray, ints: np.ndarray, noise: np.ndarray, prm: np.ndarray
) -> None:
    """Advance the gust filters of envs ``r`` one frame (ERRATA 17) with the wind draws of the frame's
    row of the noise block, and set the wind of the next frame."""
    cur = ints[I.CURSOR, r]
    n = (noise[ri, cur, 3], noise[ri, cur, 4], noise[ri, cur, 5], noise[ri, cur, 6], noise[ri, cur, 7])
    g = (fs[F.GUST0, r], fs[F.GUST1, r], fs[F.GUST2, r], fs[F.GUST3, r], fs[F.GUST4, r])
    fs[F.GUST0, r], fs[F.GUST1, r], fs[F.GUST2, r], fs[F.GUST3, r], fs[F.GUST4, r] = wind.gust_step_e(
        g, n, prm, P.GU_PHI
    )
    wind_rows(r, fs, prm)


def step_rows(
    r: Rows,
    ri: int | np.ndarray,
    U: np.ndarray,
    s: np.ndarray,
    fs: np.ndarray,
    ints: np.ndarray,
    buf: np.ndarray,
    noise: np.ndarray,
    obs: np.ndarray,
    prm: np.ndarray,
) -> None:
    """Advance envs ``r`` one frame with the finite actions ``U[:, r]`` ((2, N)); set the
    reward terms, the end code and ``I.NEED`` (the next frame needs random draws)."""
    u0 = clip(U[0, r], -prm[P.PHI_MAX], prm[P.PHI_MAX])
    u1 = clip(U[1, r], -prm[P.GAMMA_DOT_MAX], prm[P.GAMMA_DOT_MAX])
    fs[F.LA0, r] = u0
    fs[F.LA1, r] = u1
    ints[I.SEG, r] = ints[I.SEG, r] - 1
    x = dynamics.integrate_frame_e(
        state_of(s, r), u0, u1, fs[F.W0, r], fs[F.W1, r],
        prm[P.DT], int(prm[P.SUBSTEPS]), prm[P.ALPHA_PHI], prm[P.G], prm[P.GAMMA_MAX], prm[P.TAU_SPEED],
        fs[F.WIND_N, r], fs[F.WIND_E, r], fs[F.WIND_D, r],
    )  # fmt: skip
    store_state(s, r, x)
    if prm[P.WIND] > 0.5:
        gust_rows(r, ri, fs, ints, noise, prm)
    frame = ints[I.FRAME, r] + 1
    ints[I.FRAME, r] = frame
    sense_rows(r, ri, False, s, fs, ints, buf, noise, obs, prm)
    visible = fs[F.VISIBLE, r] > 0.5
    lost = where(visible, 0, ints[I.LOST, r] + 1)
    ints[I.LOST, r] = lost
    code = task.end_code_e(-s[PD, r], fs[F.RANGE, r], lost, frame, prm)
    seen = where(prm[P.TRACK_DETECTABLE] > 0.5, fs[F.DETECTABLE, r] > 0.5, visible)  # what the track term counts
    terms = task.reward_terms_e(x, seen, fs[F.CERR, r], u0, u1, code, prm)
    reward: Elem = 0.0
    for k in range(len(REWARD_ROWS)):
        fs[REWARD_ROWS[k], r] = terms[k]
        reward = reward + terms[k]
    fs[F.REWARD, r] = reward
    ints[I.CODE, r] = code
    ints[I.NEED, r] = 1 * ((ints[I.CURSOR, r] >= NOISE_BLOCK) | (ints[I.SEG, r] <= 0))


def step_numpy(
    U: np.ndarray,
    s: np.ndarray,
    fs: np.ndarray,
    ints: np.ndarray,
    buf: np.ndarray,
    noise: np.ndarray,
    obs: np.ndarray,
    prm: np.ndarray,
) -> int:
    """All envs at once on numpy; ``U`` (N, 2). Returns :data:`BAD_ACTION` on a NaN/inf action
    (nothing moves), :data:`NOT_FINITE` if a state is not finite after the step, else the
    number of envs whose next frame needs random draws."""
    if not np.all(np.isfinite(U)):
        return BAD_ACTION
    step_rows(slice(None), np.arange(s.shape[1]), U.T, s, fs, ints, buf, noise, obs, prm)
    if not np.isfinite(s).all():
        return NOT_FINITE
    return int(np.count_nonzero(ints[I.NEED]))


def sense_numpy(
    rows: np.ndarray,
    reset: bool,
    s: np.ndarray,
    fs: np.ndarray,
    ints: np.ndarray,
    buf: np.ndarray,
    noise: np.ndarray,
    obs: np.ndarray,
    prm: np.ndarray,
) -> None:
    """:func:`sense_rows` on the env index array ``rows`` (numpy)."""
    sense_rows(rows, rows, reset, s, fs, ints, buf, noise, obs, prm)


def view_numpy(rows: np.ndarray, s: np.ndarray, prm: np.ndarray) -> np.ndarray:
    """:func:`view_rows` on the env index array ``rows`` (numpy), as a bool array."""
    return np.asarray(view_rows(rows, s, prm), dtype=bool)
