"""Wind (uavtrack_env.wind, ERRATA 15-17): the wind triangle, trochoids, Dryden statistics, still air
unchanged, a policy-independent wind, and the parameters' errors. Each physics test checks the
simulation against a closed form (or a statistic of one), never against the code's own formula."""

from __future__ import annotations

import math

import numpy as np
import pytest

import uavtrack_env
from uavtrack_env import config_of, dynamics
from uavtrack_env.core import BatchCore
from uavtrack_env.dynamics import CHI, PD, PE, PHI, PN, VG
from uavtrack_env.env import UAVTrackEnv
from uavtrack_env.params import TURBULENCE, EnvConfig, WindParams
from uavtrack_env.state import F
from uavtrack_env.task import obs_names
from uavtrack_env.vector_env import UAVTrackVectorEnv

G = 9.80665

DIGEST_KEYS = ("uav_ned", "uav_attitude", "target_ned", "range", "pixel_true", "detectable")


def trajectory(env_id, backend):
    """One id's outputs under a fixed action sequence: 3 envs of a vector env (140 frames) and a
    single env (140 frames, reset when it ends), as one float64 vector."""
    import uavtrack_env
    from uavtrack_env.env import UAVTrackEnv
    from uavtrack_env.vector_env import UAVTrackVectorEnv

    preset = uavtrack_env.ENV_IDS[env_id]
    ven = UAVTrackVectorEnv(num_envs=3, preset=preset, backend=backend)
    obs, _ = ven.reset(seed=123)
    rows = [obs.ravel()]
    for t in range(140):
        a = np.stack([0.6 * np.sin(0.01 * t + np.arange(3)), 0.3 * np.cos(0.017 * t + np.arange(3))], axis=1)
        obs, r, te, tr, info = ven.step(a)
        rows += [obs.ravel(), r, te, tr] + [np.asarray(info[k], dtype=float).ravel() for k in DIGEST_KEYS]
    env = UAVTrackEnv(preset=preset)
    obs, _ = env.reset(seed=7)
    rows.append(obs)
    for t in range(140):
        obs, r, te, tr, info = env.step(np.array([0.5 * np.sin(0.02 * t), 0.2 * np.cos(0.03 * t)]))
        rows += [obs, [r, te, tr]] + [np.atleast_1d(np.asarray(info[k], dtype=float)) for k in DIGEST_KEYS]
        if te or tr:
            obs, _ = env.reset()
            rows.append(obs)
    return np.concatenate([np.asarray(x, dtype=float).ravel() for x in rows])


def digest(x):
    """Four fixed random projections of ``x`` (robust to a last-bit difference, not to a change)."""
    w = np.random.default_rng(2026).standard_normal((4, x.size))
    return w @ np.nan_to_num(x)


# Recorded on main 64a0199, before the wind existed (the same trajectory(), both back ends gave these).
STILL_AIR_DIGESTS = {
    "UAVTrack-Paper-v0": (8776.85318439614, -22808.234337003072, -6337.580608173882, -9526.766876483016),
    "UAVTrack-v0": (-39539.004215912515, 8945.155823702986, -17827.2278479144, -18563.946150832006),
    "UAVTrack-Maneuver-v0": (-39514.62526028843, 8988.30472363772, -17874.63681783125, -18615.46273420939),
    "UAVTrack-Persistent-v0": (-90417.1794450922, 600308.2048781888, 279284.29648130573, 1045885.6462263033),
    "UAVTrack-Persistent-Maneuver-v0": (
        -160058.24773451386,
        1171446.0640694594,
        -988432.1835591632,
        -1537170.3554638121,
    ),
    "UAVTrack-Persistent-v1": (-90417.37483278316, 600317.0624671152, 279279.27976224455, 1045879.7155704687),
    "UAVTrack-Persistent-Maneuver-v1": (-160058.4464724842, 1171454.9158797516, -988437.2049591223, -1537176.28068487),
}


@pytest.mark.parametrize("backend", ["numba", "numpy"])
@pytest.mark.parametrize("env_id", sorted(STILL_AIR_DIGESTS))
def test_still_air_ids_are_unchanged_by_the_wind_model(env_id, backend):
    """Every id that existed before the wind gives the outputs it gave then (to 1e-10 of four random
    projections of ~20,000 outputs: a change of one output by 1e-6 of its size shows)."""
    if backend == "numba":
        pytest.importorskip("numba")
    assert not config_of(env_id).wind.enabled
    got = digest(trajectory(env_id, backend))
    np.testing.assert_allclose(got, STILL_AIR_DIGESTS[env_id], rtol=1e-10)


def _steady(speed, from_deg):
    """A steady wind of ``speed`` from ``from_deg``, no gusts."""
    return {
        "steady_min": speed,
        "steady_max": speed,
        "from_deg": from_deg,
        "sigma_u": 0.0,
        "sigma_v": 0.0,
        "sigma_w": 0.0,
    }


@pytest.mark.parametrize("from_deg", [0.0, 63.0, 135.0, 250.0])
def test_straight_flight_crabs_into_the_wind(from_deg):
    """Wings level in a steady wind: the track obeys the wind triangle. From the simulated positions
    (finite differences over a frame), with ``c`` the course's unit vector and ``n`` its right normal:
    ``sin(psi - chi) = -(w . n) / V_a`` and ``V_g = V_a cos(psi - chi) + w . c``; the observation's
    crab angle, ground speed and airspeed say the same."""
    env = UAVTrackEnv(preset="wind", wind=_steady(6.0, from_deg))
    obs, info = env.reset(seed=3)
    names = obs_names(env.config)
    V_a = env.config.aircraft.V_g
    w = np.asarray(info["wind_steady_ned"])
    frm = math.radians(from_deg)
    np.testing.assert_allclose(w, [-6.0 * math.cos(frm), -6.0 * math.sin(frm), 0.0], atol=1e-12)
    dt = env.config.camera.dt
    p0 = np.asarray(info["uav_ned"])
    obs, _, _, _, info = env.step(np.zeros(2))
    v = (np.asarray(info["uav_ned"]) - p0) / dt
    chi = math.atan2(v[1], v[0])
    psi = info["uav_attitude"][2]
    c, n = np.array([math.cos(chi), math.sin(chi), 0.0]), np.array([-math.sin(chi), math.cos(chi), 0.0])
    crab = math.atan2(math.sin(psi - chi), math.cos(psi - chi))
    assert crab == pytest.approx(math.asin(-(w @ n) / V_a), abs=1e-9)
    assert np.linalg.norm(v) == pytest.approx(V_a * math.cos(crab) + w @ c, rel=1e-9)
    assert obs[names.index("crab")] == pytest.approx(crab, abs=1e-6)
    assert obs[names.index("V_g")] == pytest.approx(np.linalg.norm(v), rel=1e-6)
    assert obs[names.index("airspeed")] == pytest.approx(V_a, rel=1e-6)


def test_headwind_and_tailwind_ground_speeds():
    """Flying into the wind the ground speed is V_a - |w|, with it V_a + |w|, and no crab."""
    for from_deg, sign in ((0.0, -1.0), (180.0, 1.0)):
        env = UAVTrackEnv(preset="wind", wind=_steady(5.0, from_deg))
        env.reset(seed=0)
        env.core.sT[CHI, 0] = 0.0  # nose north
        p0 = env.core.sT[[PN, PE, PD], 0].copy()
        _, _, _, _, info = env.step(np.zeros(2))
        v = (np.asarray(info["uav_ned"]) - p0) / env.config.camera.dt
        np.testing.assert_allclose(v, [15.0 + sign * 5.0, 0.0, 0.0], atol=1e-9)


@pytest.mark.parametrize("substeps", [1, 4])
def test_constant_bank_turn_in_steady_wind_is_a_trochoid(substeps):
    """phi held at phi_c, gamma_a = 0, steady wind w: psi(t) = psi0 + Omega t with Omega = g tan(phi) / V_a
    and the ground track the trochoid p(t) = p0 + (V_a / Omega) (sin psi - sin psi0, cos psi0 - cos psi)
    + w t. The truth integrator (the env's, at the env's 20 Hz frame) stays within 1e-6 m of it over
    a full turn."""
    V_a, phi, dt = 15.0, math.radians(30.0), 0.05
    w = np.array([4.0, -3.0, 0.0])
    s = np.zeros(12)
    s[VG], s[PHI], s[CHI], s[PD] = V_a, phi, 0.7, -100.0
    omega = G * math.tan(phi) / V_a
    frames = int(math.ceil(2 * math.pi / omega / dt))
    u = np.array([phi, 0.0])
    tgt = np.zeros(2)
    err = 0.0
    x = s.copy()
    for k in range(1, frames + 1):
        x = dynamics.integrate_frame(x, u, tgt, dt, substeps, 3.0, G, math.radians(45), 2.0, wind=w)
        t = k * dt
        psi = 0.7 + omega * t
        R = V_a / omega
        pn = R * (math.sin(psi) - math.sin(0.7)) + w[0] * t
        pe = R * (math.cos(0.7) - math.cos(psi)) + w[1] * t
        err = max(err, abs(x[PN] - pn), abs(x[PE] - pe), abs(x[PD] + 100.0))
        assert x[CHI] == pytest.approx(psi, abs=1e-12)
    assert frames * dt >= 2 * math.pi / omega
    assert err < 1e-6


def _autocorrelation(x, lags):
    """Normalised autocorrelation of stationary rows ``x`` (envs, frames), pooled over envs."""
    x = x - x.mean()
    var = np.mean(x * x)
    return np.array([np.mean(x[:, : x.shape[1] - k] * x[:, k:]) / var for k in lags])


def _first_crossing(rho, level):
    """Fractional lag where the autocorrelation first falls below ``level`` (linear interpolation)."""
    k = int(np.flatnonzero(rho < level)[0])
    return k - 1 + (rho[k - 1] - level) / (rho[k - 1] - rho[k])


def _solve(f, lo, hi):
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if f(lo) * f(mid) > 0 else (lo, mid)
    return 0.5 * (lo + hi)


def test_dryden_gusts_have_the_model_variance_and_correlation_length():
    """1,024 envs x 4,000 frames (200 s) of moderate turbulence in calm air: each component's
    variance is sigma^2 and its correlation length L within 5 %. The length is read where the
    empirical autocorrelation crosses 1/e, against the Dryden closed forms
    R_u / sigma^2 = exp(-V tau / L) (crossing at V tau / L = 1) and
    R_v / sigma^2 = exp(-x) (1 - x / 2) (crossing where that equals 1/e)."""
    sig = TURBULENCE["moderate"]
    wind = WindParams(from_deg=180.0, sigma_u=sig[0], sigma_v=sig[1], sigma_w=sig[2])  # blows north: u north
    cfg = config_of("UAVTrack-Persistent-Wind-v1").replace(wind=wind)
    n, frames = 1024, 4000
    core = BatchCore(cfg, n)
    core.reset_envs(range(n), range(10_000, 10_000 + n))
    out = np.empty((3, n, frames))
    for k in range(frames):
        core.advance(np.zeros((n, 2)))
        out[:, :, k] = core.fsT[F.WIND_N : F.WIND_D + 1]
    V_a, dt = cfg.aircraft.V_g, cfg.camera.dt
    x_lat = _solve(lambda x: math.exp(-x) * (1 - x / 2) - math.exp(-1), 0.0, 1.5)
    for comp, sigma, L, x_cross in (
        (0, sig[0], wind.L_u, 1.0),
        (1, sig[1], wind.L_v, x_lat),
        (2, sig[2], wind.L_w, x_lat),
    ):
        x = out[comp]
        assert np.var(x) == pytest.approx(sigma**2, rel=0.05)
        max_lag = int(3 * L / V_a / dt)
        rho = _autocorrelation(x, range(max_lag))
        L_hat = _first_crossing(rho, math.exp(-1)) * dt * V_a / x_cross
        assert L_hat == pytest.approx(L, rel=0.05)
        # and the shape: three lags against the closed form
        for frac in (0.5, 1.0, 2.0):
            k = int(round(frac * L / V_a / dt))
            xx = k * dt * V_a / L
            model = math.exp(-xx) if comp == 0 else math.exp(-xx) * (1 - xx / 2)
            assert rho[k] == pytest.approx(model, abs=0.03)


def test_the_wind_does_not_depend_on_the_policy_or_the_front_end():
    """Same seed, different actions: the same wind at every frame; env 1 of a batch meets the wind a
    single env meets on its seed."""
    a = UAVTrackVectorEnv(num_envs=2, preset="persistent_wind_v1")
    b = UAVTrackVectorEnv(num_envs=2, preset="persistent_wind_v1")
    _, ia = a.reset(seed=[11, 12])
    _, ib = b.reset(seed=[11, 12])
    single = UAVTrackEnv(preset="persistent_wind_v1")
    _, i1 = single.reset(seed=12)
    rng = np.random.default_rng(0)
    wa, wb, w1 = [ia["wind_ned"]], [ib["wind_ned"]], [i1["wind_ned"]]
    for _ in range(300):
        _, _, _, _, ia = a.step(np.zeros((2, 2)))
        _, _, _, _, ib = b.step(rng.uniform(-0.5, 0.5, (2, 2)) * [1.0, 0.02])
        _, _, _, _, i1 = single.step(np.array([0.3, 0.0]))
        wa.append(ia["wind_ned"]), wb.append(ib["wind_ned"]), w1.append(i1["wind_ned"])
    wa, wb, w1 = np.array(wa), np.array(wb), np.array(w1)
    assert np.array_equal(wa, wb)
    assert np.array_equal(wa[:, 1], w1)
    assert np.std(wa[:, 0, 0]) > 0.1  # it is a gusty wind, not a constant
    assert not np.array_equal(np.asarray(ia["uav_ned"]), np.asarray(ib["uav_ned"]))  # the aircraft differ


def test_wind_ids_observe_air_data_and_keep_the_truth_in_info():
    for env_id, n_obs in (("UAVTrack-Wind-v0", 10), ("UAVTrack-Persistent-Wind-v1", 13)):
        cfg = config_of(env_id)
        names = obs_names(cfg)
        assert len(names) == n_obs and names[-2:] == ("airspeed", "crab")
        env = UAVTrackEnv(config=cfg)
        obs, info = env.reset(seed=5)
        assert obs.shape == (n_obs,) and env.observation_space.contains(obs)
        for _ in range(200):
            obs, _, te, tr, info = env.step(np.array([0.2, 0.0]))
            assert env.observation_space.contains(obs)
            if te or tr:
                obs, info = env.reset()
        assert 0.0 <= np.linalg.norm(info["wind_steady_ned"]) <= 8.0 and info["wind_steady_ned"][2] == 0.0
    # the course entry of the persistent id is the course over the ground
    env = UAVTrackEnv(preset="persistent_wind_v1", wind=_steady(7.0, 90.0))
    env.reset(seed=1)
    p0 = env.core.sT[[PN, PE], 0].copy()
    obs, _, _, _, info = env.step(np.zeros(2))
    v = (np.asarray(info["uav_ned"])[:2] - p0) / env.config.camera.dt
    assert obs[obs_names(env.config).index("course")] == pytest.approx(math.atan2(v[1], v[0]), abs=1e-6)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"steady_min": -1.0}, "WindParams.steady_min"),
        ({"steady_max": -0.5}, "WindParams.steady_max"),
        ({"steady_min": 3.0, "steady_max": 2.0}, "WindParams.steady_max"),
        ({"sigma_u": -0.1}, "WindParams.sigma_u"),
        ({"sigma_w": float("nan")}, "WindParams.sigma_w"),
        ({"L_u": 0.0}, "WindParams.L_u"),
        ({"L_w": -50.0}, "WindParams.L_w"),
        ({"from_deg": 400.0}, "WindParams.from_deg"),
        ({"from_deg": "north"}, "WindParams.from_deg"),
    ],
)
def test_bad_wind_parameters_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        WindParams(**kwargs)
    with pytest.raises(ValueError, match=field):
        UAVTrackEnv(preset="wind", wind=kwargs)


def test_a_wind_as_fast_as_the_aircraft_is_refused():
    with pytest.raises(ValueError, match="WindParams.steady_max = 15.0 must be below the airspeed AircraftParams.V_g"):
        EnvConfig(wind=WindParams(steady_max=15.0))
    with pytest.raises(ValueError, match="WindParams.steady_max"):
        config_of("UAVTrack-Wind-v0", V_g=8.0)
    assert config_of("UAVTrack-Wind-v0", V_g=8.5).wind.steady_max == 8.0


def test_the_wind_ids_run_on_both_back_ends_alike():
    pytest.importorskip("numba")
    for env_id in ("UAVTrack-Wind-v0", "UAVTrack-Persistent-Wind-v1"):
        np.testing.assert_allclose(trajectory(env_id, "numba"), trajectory(env_id, "numpy"), rtol=1e-9, atol=1e-9)
    assert uavtrack_env.preset_of("UAVTrack-Persistent-Wind-v1") == "persistent_wind_v1"


# --------------------------------------------------------------------------- wind-aware supervised laws
def _run(policy, env, steps, seed):
    obs, info = env.reset(seed=seed)
    out = []
    for t in range(steps):
        a, _ = policy.predict(obs, episode_start=np.array([t == 0]))
        out.append(a)
        obs, _, te, tr, info = env.step(a)
        if te or tr:
            break
    return np.array(out), info


def test_the_wind_aware_laws_are_registered_and_are_the_plain_ones_in_still_air():
    """In still air (no air data in the observation) the wind-aware law differs from the plain one
    by its gust margin alone: without the margin its actions are the plain law's, bitwise."""
    from baselines import POLICIES
    from baselines.supervised_clock import SupervisedGLSlidingClock

    assert {"supervised_gl_sliding_wind", "supervised_gl_sliding_deviated_wind"} <= set(POLICIES)
    env = UAVTrackEnv(preset="persistent_v1")
    plain, _ = _run(POLICIES["supervised_gl_sliding"](env), env, 1500, 4)
    aware, _ = _run(SupervisedGLSlidingClock(env, a=-math.inf, air_data=True), env, 1500, 4)
    assert np.array_equal(plain, aware)
    margin, _ = _run(POLICIES["supervised_gl_sliding_wind"](env), env, 1500, 4)
    assert not np.array_equal(plain, margin)


@pytest.mark.parametrize("air_data", [False, True])
def test_dead_reckoning_on_the_observed_ground_speed_follows_the_aircraft(air_data):
    """A steady 7 m/s wind from the side and ahead, 60 s of flight: with the air data the supervisor's
    dead-reckoned displacement stays within 2 m of the true one; on the airspeed alone it is off by
    about |V_g - V_a| t (tens of metres)."""
    from baselines.supervised_clock import SupervisedGLSlidingClock

    env = UAVTrackEnv(preset="persistent_wind_v1", wind=_steady(7.0, 30.0))
    pol = SupervisedGLSlidingClock(env, a=-math.inf, air_data=air_data)
    obs, info = env.reset(seed=2)
    p0 = np.asarray(info["uav_ned"])[:2]
    for t in range(1200):
        a, _ = pol.predict(obs, episode_start=np.array([t == 0]))
        obs, _, te, tr, info = env.step(a)
        assert not (te or tr)
    err = np.linalg.norm(pol.supervisor.nav.pos[0] - (np.asarray(info["uav_ned"])[:2] - p0))
    assert (err < 2.0) if air_data else (err > 20.0), err


def test_the_wind_triangle_roll_gives_the_commanded_course_rate():
    """ERRATA 18: in a steady wind, the roll ``atan(V_g chi_dot / (g cos(psi - chi)))`` held for a frame
    turns the ground track at ``chi_dot`` (measured from the simulated positions), where the still-air
    roll ``atan(V_a chi_dot / g)`` does not."""
    from baselines.policy import Constants
    from baselines.supervisor import roll_toward

    chi_dot = 0.1  # [rad/s], k_heading = 1 on a bearing of 0.1 rad
    rates = {}
    for aware in (True, False):
        env = UAVTrackEnv(preset="persistent_wind_v1", wind=_steady(7.0, 100.0))
        obs, info = env.reset(seed=8)
        c = Constants.from_config(env.config)
        names = obs_names(env.config)
        V_g, crab = obs[names.index("V_g")], obs[names.index("crab")]
        phi = roll_toward(0.1, 0.0, c, 1.0, V_g, math.cos(crab)) if aware else roll_toward(0.1, 0.0, c, 1.0)
        env.core.sT[PHI, 0] = phi  # already banked: the course rate of that roll, not of the roll's lag
        ps = [np.asarray(info["uav_ned"])[:2]]
        for _ in range(2):
            _, _, _, _, info = env.step(np.array([phi, 0.0]))
            ps.append(np.asarray(info["uav_ned"])[:2])
        v1, v2 = ps[1] - ps[0], ps[2] - ps[1]
        rates[aware] = math.atan2(v1[0] * v2[1] - v1[1] * v2[0], v1 @ v2) / env.config.camera.dt
    assert rates[True] == pytest.approx(chi_dot, rel=0.01)
    assert abs(rates[False] / chi_dot - 1.0) > 0.05


def test_the_wind_aware_gl_sliding_is_the_paper_law_in_still_air_and_aims_the_ground_path_in_wind():
    """ERRATA 19. In still air (no air data) ``gl_sliding_wind`` acts as ``gl_sliding``, bitwise. In gusty
    wind the flight path over the ground it aims, ``asin(dh/dt / V_g)`` from the observed altitude and
    ground speed, is the true path of the frame just flown (from the simulated positions) to within
    what gamma turns in one frame."""
    from baselines import POLICIES

    env = UAVTrackEnv(preset="random")
    plain, _ = _run(POLICIES["gl_sliding"](env), env, 400, 6)
    aware, _ = _run(POLICIES["gl_sliding_wind"](env), env, 400, 6)
    assert np.array_equal(plain, aware)
    env = UAVTrackEnv(preset="wind", wind={"sigma_w": 1.4})
    pol = POLICIES["gl_sliding_wind"](env)
    obs, info = env.reset(seed=6)
    errs, slips = [], []
    p_prev = None
    for t in range(300):
        a, _ = pol.predict(obs, episode_start=np.array([t == 0]))
        p = np.asarray(info["uav_ned"])
        if p_prev is not None:
            v = (p - p_prev) / env.config.camera.dt
            true_path = math.asin(-v[2] / np.linalg.norm(v))
            errs.append(abs(pol.gamma_path[0] - true_path))
            slips.append(abs(true_path - obs[5]))  # what the still-air law aims instead: gamma_a
        p_prev = p
        obs, _, te, tr, info = env.step(a)
        if te or tr:
            break
    assert len(errs) > 50
    assert max(errs) < 0.5 * 0.05 and np.median(errs) < 1e-3  # gamma_dot_max * dt bounds the in-frame turn
    assert np.median(slips) > 10 * np.median(errs)


@pytest.mark.parametrize("L", [1e-3, 1.0, 50.0, 200.0, 5e3, 1e5])
def test_the_gust_filters_noise_covariance_is_exact_for_every_scale_length(L):
    """ERRATA 17's frame covariance ``int_0^dt e^{-2at} [[t^2, t], [t, 1]] dt`` against a fine quadrature,
    over the whole allowed range of scale lengths (a long one, ``L / V_a`` of hours, cancels in the closed
    form): the coefficients are finite and their Cholesky factor reproduces it to 1e-9."""
    from uavtrack_env import wind as W

    dt, V_a = 0.05, 15.0
    c = W.coefficients(WindParams(sigma_u=1.0, sigma_v=1.0, sigma_w=1.0, L_u=L, L_v=L, L_w=L), V_a, dt)
    assert all(math.isfinite(x) for x in c)
    a = V_a / L
    t = np.linspace(0.0, min(dt, 40.0 / (2.0 * a)), 400_001)  # beyond 40 decay lengths: below 1e-17 of the integral
    w = np.exp(-2.0 * a * t)
    want = np.array(
        [[np.trapezoid(t * t * w, t), np.trapezoid(t * w, t)], [np.trapezoid(t * w, t), np.trapezoid(w, t)]]
    )
    q11, q21, q22 = c[5], c[6], c[7]
    chol = np.array([[q11, 0.0], [q21, q22]])
    np.testing.assert_allclose(chol @ chol.T, want, rtol=1e-8, atol=1e-14)
    assert c[1] ** 2 == pytest.approx(want[1, 1], rel=1e-8)  # u: the noise variance over the frame
