"""How much room the persistent ids leave above the supervised law: the figures behind the README's
"Training on the persistent ids" (issue: learned agents that beat the supervised laws).

    python -m experiments.persistent_headroom     # UAVTrack-Persistent-v0, training seeds 0-47, ~3 min
    python -m experiments.persistent_headroom --env-id UAVTrack-Persistent-Maneuver-v0 --json headroom.json

On the same episodes (training seeds, never the held-out ones) it measures, as paired differences
against ``supervised_gl_sliding`` with its tuned parameters (mean +- standard error over episodes):

1. one supervisor parameter at a time (standoff, cruise altitude, break-off margin, climb angle):
   is the tuned law at a local optimum of its own parameters?
2. the per-episode oracle over those variants: each episode flown with whichever variant did best
   on it (an upper bound for a policy that only picks the parameters per episode);
3. a constant bias on the roll command or the climb rate in TRACK (the residual's smallest move);
4. the trailing gap: the share of the horizon still out of view when the episode ends (what a
   clock-aware policy could at most recover at the end);
5. the privileged planner, the ceiling row, with its tuned parameters and one at a time.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from agents.harness.episodes import run_episodes
from agents.harness.signals import trailing_gap
from baselines.privileged import RacetrackPlanner
from baselines.supervised import SupervisedGLSliding
from baselines.supervisor import TRACK, SupervisorParams

SUPERVISOR_GRID = {
    "standoff": [400.0, 550.0, 900.0, 1100.0],
    "cruise_altitude": [45.0, 80.0, 120.0],
    "break_margin_deg": [0.5, 4.0],
    "climb_deg": [15.0, 45.0],
}
BIASES = {"roll": [0.1, 0.3], "climb_rate": [0.02, -0.02]}  # [rad] on phi_c, [rad/s] on gamma_dot, in TRACK
PRIVILEGED_GRID = {"leg": [550.0, 750.0], "h_ref": [80.0, 130.0], "offset_deg": [15.0, 25.0]}


def _frac(rows) -> np.ndarray:
    return np.array([r["frac_horizon_in_view"] for r in rows])


def _paired(x: np.ndarray, base: np.ndarray) -> dict:
    d = x - base
    return {"mean": float(x.mean()), "diff": float(d.mean()), "se": float(d.std(ddof=1) / np.sqrt(len(d)))}


def headroom(env_id: str, seeds: list[int], env_kwargs: dict | None = None) -> dict:
    """The five measurements of the module docstring on the episodes ``seeds`` of ``env_id``."""
    kw = dict(batch=len(seeds), env_kwargs=env_kwargs or {})

    class Biased:  # the supervised law with a constant offset on its command in TRACK
        def __init__(self, env, bias):
            self.law, self.bias = SupervisedGLSliding(env), np.asarray(bias, dtype=np.float64)

        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            action, state = self.law.predict(observation, state, episode_start, deterministic)
            action = np.array(action, dtype=np.float64, copy=True).reshape(-1, 2)
            action[self.law.supervisor.mode == TRACK] += self.bias
            return action, state

    rows, series = run_episodes("supervised_gl_sliding", env_id, seeds, **kw)
    base = _frac(rows)
    out = {"env_id": env_id, "seeds": [seeds[0], seeds[-1]], "supervised_gl_sliding": float(base.mean())}
    variants = {}
    for name, values in SUPERVISOR_GRID.items():
        for v in values:
            params = SupervisorParams(**{name: v})
            rows_v, _ = run_episodes(lambda env, p=params: SupervisedGLSliding(env, params=p), env_id, seeds, **kw)
            variants[f"{name}={v:g}"] = _frac(rows_v)
    out["supervisor_parameters"] = {k: _paired(x, base) for k, x in variants.items()}
    stack = np.vstack([base, *variants.values()])
    out["per_episode_oracle"] = _paired(stack.max(axis=0), base)
    biases = {}
    for which, values in BIASES.items():
        for v in values:
            bias = (v, 0.0) if which == "roll" else (0.0, v)
            rows_b, _ = run_episodes(lambda env, b=bias: Biased(env, b), env_id, seeds, **kw)
            biases[f"{which}+{v:g}"] = _paired(_frac(rows_b), base)
    out["track_biases"] = biases
    gap = trailing_gap(series["pixel_err"])
    out["trailing_gap"] = {"mean": float(gap.mean()), "episodes_ending_out_of_view": int((gap > 0).sum())}
    priv_rows, _ = run_episodes("privileged_racetrack", env_id, seeds, **kw)
    priv = _frac(priv_rows)
    out["privileged_racetrack"] = _paired(priv, base)
    pvars = {}
    for name, values in PRIVILEGED_GRID.items():
        for v in values:
            rows_p, _ = run_episodes(lambda env, n=name, x=v: RacetrackPlanner(env, **{n: x}), env_id, seeds, **kw)
            pvars[f"{name}={v:g}"] = _paired(_frac(rows_p), priv)  # against the tuned planner
    out["privileged_parameters"] = pvars
    return out


def _print(r: dict) -> None:
    first, last = r["seeds"]
    print(f"{r['env_id']}, seeds {first}..{last}: supervised_gl_sliding {r['supervised_gl_sliding']:.4f}")
    print("  supervisor parameters (one at a time; diff vs tuned, +- s.e.):")
    for k, v in r["supervisor_parameters"].items():
        print(f"    {k:24s} {v['mean']:.4f}  {v['diff']:+.4f} +- {v['se']:.4f}")
    o = r["per_episode_oracle"]
    print(f"  per-episode oracle over those variants: {o['mean']:.4f}  {o['diff']:+.4f}")
    print("  constant bias in TRACK:")
    for k, v in r["track_biases"].items():
        print(f"    {k:24s} {v['mean']:.4f}  {v['diff']:+.4f} +- {v['se']:.4f}")
    g = r["trailing_gap"]
    n_out = g["episodes_ending_out_of_view"]
    print(f"  trailing gap: {g['mean']:.4f} of the horizon ({n_out} episodes end out of view)")
    p = r["privileged_racetrack"]
    print(f"  privileged_racetrack {p['mean']:.4f} ({p['diff']:+.4f} over the supervisor); its parameters:")
    for k, v in r["privileged_parameters"].items():
        print(f"    {k:24s} {v['mean']:.4f}  {v['diff']:+.4f} +- {v['se']:.4f}")


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--env-id", default="UAVTrack-Persistent-v0", help="a persistent id")
    ap.add_argument("--episodes", type=int, default=48, help="episodes (seeds seed_base ...)")
    ap.add_argument("--seed-base", type=int, default=0, help="first seed (default: the training seeds)")
    ap.add_argument("--env-kwargs", type=json.loads, default={}, help="env overrides, a JSON object")
    ap.add_argument("--json", default=None, help="also write the figures to this file")
    args = ap.parse_args(argv)
    if args.episodes < 2:
        ap.error(f"--episodes {args.episodes} must be >= 2 (standard errors)")
    r = headroom(args.env_id, list(range(args.seed_base, args.seed_base + args.episodes)), args.env_kwargs)
    _print(r)
    if args.json:
        with open(args.json, "x") as f:  # never overwrite a result
            json.dump(r, f, indent=1)
    return r


if __name__ == "__main__":
    main()
    sys.exit(0)
