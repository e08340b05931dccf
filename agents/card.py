"""Publish a trained agent under ``agents/pretrained/<env-id>/`` with its model card.

    python -m agents.card runs/<run> --which best --episodes 100

copies ``model.zip``, ``vecnormalize.json``, ``agent.json`` and the run record
(``run.json``) of the chosen agent of a run folder, benchmarks it against both
baselines on validation episodes and writes ``README.md`` (the model card: config,
timesteps, seed, training wall time and fps, the benchmark table). As a command it runs
torch on ``$UAVTRACK_TORCH_THREADS`` threads (default 1; :func:`agents.cli.set_torch_threads`).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
from typing import Any

import yaml

from .cli import run_main, set_torch_threads
from .files.agentfiles import AGENT_FILE, MODEL_FILE
from .files.loading import load_agent
from .files.safeio import check_regular, child, read_json
from .harness.benchmark import BenchmarkOptions, run_benchmark
from .harness.episodes import PRETRAINED_DIR, available_baselines
from .wrappers import VECNORMALIZE_FILE

FILES = (MODEL_FILE, VECNORMALIZE_FILE, AGENT_FILE)

SAFETY_NOTE = (
    "**Safe to load.** `load_agent` reads this folder without unpickling anything: `agent.json` and "
    "`vecnormalize.json` are JSON data, and only the network weights are read from `model.zip` "
    "(`torch.load(weights_only=True)`; the zip's pickled entries are never decoded). Do not load agent "
    "folders from others with `trust=True`, and do not unpickle their `*.pkl` files (`pickle.load`, "
    "`VecNormalize.load`, SB3's `PPO.load`): a crafted pickle runs any code on your machine."
)


def publish(
    run_dir: str, which: str = "best", episodes: int = 100, dest_root: str = PRETRAINED_DIR, notes: str = ""
) -> tuple[str, dict[str, Any]]:
    """Copy the agent ``run_dir/which`` to ``dest_root/<env_id>/`` and write its model card."""

    if not os.path.isdir(run_dir):
        raise FileNotFoundError(f"run folder {run_dir} does not exist")
    src = child(run_dir, which, where="--which")
    load_agent(src)  # the agent validated as data (env id one of ours, weights only, statistics) before any copy
    meta = read_json(os.path.join(src, AGENT_FILE), "agent metadata")
    run = read_json(os.path.join(run_dir, "run.json"), "run record")
    env_id = meta["env_id"]  # checked by load_agent: one of the uavtrack ids
    dest = child(dest_root, env_id, where="published agent")
    os.makedirs(dest, exist_ok=True)
    for name in FILES:
        shutil.copy(check_regular(os.path.join(src, name), src, name), os.path.join(dest, name))
    run["published"] = {"from": os.path.abspath(src), "which": which, "num_timesteps": meta["num_timesteps"]}
    with open(os.path.join(dest, "run.json"), "w") as f:
        json.dump(run, f, indent=2)

    opts = BenchmarkOptions(
        policies=[f"ppo_pretrained={dest}", *available_baselines()],
        env_ids=[env_id],
        episodes=episodes,
        split="validation",  # the card's quick table: validation seeds (the published table is the test split's)
        out=os.path.join(run_dir, f"card_benchmark_{which}"),
        overwrite=True,  # the card's own benchmark, rewritten with the card
        progress_bar=True,
        workers=1,
    )
    result = run_benchmark(opts)
    opt = run["options"]
    hp = run["hyperparams"]
    wall = run.get("wall_time_s")
    lines = [
        f"# PPO agent for `{env_id}`",
        "",
        f"Trained with `python train.py --env-id {env_id} --seed {run['seed']} --timesteps {run['total_timesteps']}`"
        f" (this agent: the `{which}` model, {meta['num_timesteps']:,} timesteps; chosen by the periodic evaluation"
        f" on {opt['eval_episodes']} episodes with seeds from 500,000).",
        "",
        "| field | value |",
        "|---|---|",
        f"| algorithm | {meta['algo'].upper()} (stable-baselines3 {run['packages'].get('stable_baselines3', '?')}) |",
        f"| env id | `{env_id}` |",
        f"| timesteps of this agent | {meta['num_timesteps']:,} (run budget {run['total_timesteps']:,}) |",
        f"| seed | {run['seed']} (training envs seeds {run['seed']}..{run['seed'] + run['n_envs'] - 1}) |",
        f"| n_envs / vec env | {run['n_envs']} / {run['vec_env']} |",
        f"| training wall time | {wall / 60:.1f} min at {run['fps']:.0f} env-steps/s (2 shared CPU cores) |"
        if wall
        else "| training wall time | (run stopped before the end; see run.json) |",
        f"| training env_kwargs (reward weights) | `{run.get('train_env_kwargs', opt.get('env_kwargs'))}` |",
        f"| git commit | `{run['git_commit']}` |",
        "",
        "Hyper-parameters (as in `agents/hyperparams/ppo.yml` when trained):",
        "",
        "```yaml",
        yaml.safe_dump({env_id: hp}, sort_keys=False).strip(),
        "```",
        "",
        "Observations are normalised with the saved `vecnormalize.json` (frozen at evaluation); the network acts in",
        "[-1, 1], mapped to (phi^c [rad], gamma_dot [rad/s]). Load it with",
        "`agents.load_agent('agents/pretrained/" + env_id + "')`.",
        "",
        SAFETY_NOTE,
        "",
        f"## Benchmark: {episodes} validation episodes (seeds 500,000 + i), `python evaluate.py`",
        "",
        result["table"],
    ]
    if notes:
        lines += ["", "## Notes", "", notes]
    with open(os.path.join(dest, "README.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    return dest, result


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run_dir")
    p.add_argument("--which", default="best")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--notes", default="")
    args = p.parse_args(argv)

    def run() -> int:
        set_torch_threads()
        dest, result = publish(args.run_dir, args.which, args.episodes, notes=args.notes)
        print(result["table"])
        print(f"published to {dest}")
        return 0

    return run_main("python -m agents.card", run)


if __name__ == "__main__":
    raise SystemExit(main())
