"""Load a pretrained agent, fly one episode under Gymnasium's RecordVideo, and write an mp4 (and a GIF / a still).

    python examples/record_episode.py                           # UAVTrack-v0's pretrained agent -> videos/*.mp4
    python examples/record_episode.py --env-id UAVTrack-Maneuver-v0 --gif --still docs/figures/episode_still.png

Needs the ``video`` extra (``pip install "uavtrack[video]"``: moviepy, which RecordVideo writes with, and
imageio for the GIF). The agent loads without unpickling anything (:func:`agents.load_agent`); the env
renders headless (``render_mode="rgb_array"``): the top-down view, the camera image and the telemetry.
"""

from __future__ import annotations

import argparse
import os
import sys

import gymnasium as gym
import numpy as np


class FrameTap(gym.Wrapper):
    """Keeps every ``every``-th frame that passes through ``render()`` (RecordVideo renders every step)."""

    def __init__(self, env, every: int = 4):
        super().__init__(env)
        self.every, self.count, self.frames = every, 0, []

    def render(self):
        frame = self.env.render()
        if isinstance(frame, np.ndarray) and self.count % self.every == 0:
            self.frames.append(frame.copy())
        self.count += 1
        return frame


def main(argv=None) -> dict:
    import uavtrack_env  # noqa: F401  (registers the ids)
    from agents import load_agent
    from agents.harness.episodes import pretrained_agents

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env-id", default="UAVTrack-v0")
    p.add_argument("--agent", default=None, help="agent folder (default: the packaged pretrained agent of --env-id)")
    p.add_argument("--seed", type=int, default=1_000_000, help="reset seed (the first held-out benchmark episode)")
    p.add_argument("--out", default="videos", help="folder of the mp4 (and GIF)")
    p.add_argument("--gif", action="store_true", help="also write a GIF (every 4th frame)")
    p.add_argument("--still", default=None, help="also write the frame at mid-episode as this PNG")
    p.add_argument("--max-steps", type=int, default=None, help="stop after this many steps (default: the episode)")
    args = p.parse_args(argv)

    path = args.agent or pretrained_agents().get(args.env_id)
    if path is None:
        raise SystemExit(f"no pretrained agent for {args.env_id}; pass --agent <folder>")
    agent = load_agent(path, env_id=args.env_id)
    os.makedirs(args.out, exist_ok=True)
    prefix = f"ppo-{args.env_id}-seed{args.seed}"
    tap = FrameTap(gym.make(args.env_id, render_mode="rgb_array"))
    env = gym.wrappers.RecordVideo(tap, args.out, episode_trigger=lambda i: i == 0, name_prefix=prefix)
    obs, info = env.reset(seed=args.seed)
    steps, ret, done = 0, 0.0, False
    while not done and (args.max_steps is None or steps < args.max_steps):
        action, _ = agent.predict(obs, deterministic=True)
        obs, reward, terminated, truncated, info = env.step(action)
        ret, steps, done = ret + float(reward), steps + 1, terminated or truncated
    env.close()  # RecordVideo writes the mp4 when the recording stops
    out = {
        "mp4": os.path.join(args.out, f"{prefix}-episode-0.mp4"),
        "steps": steps,
        "return": ret,
        "end_reason": info.get("end_reason", "stopped"),
    }
    if args.gif:
        import imageio.v2 as imageio

        out["gif"] = os.path.join(args.out, f"{prefix}.gif")
        imageio.mimsave(out["gif"], tap.frames, duration=4 / env.metadata["render_fps"], loop=0)
    if args.still:
        from PIL import Image

        os.makedirs(os.path.dirname(os.path.abspath(args.still)), exist_ok=True)
        Image.fromarray(tap.frames[len(tap.frames) // 2]).save(args.still)
        out["still"] = args.still
    print(
        f"{args.env_id}: {steps} steps, return {ret:.1f}, end {out['end_reason']}; wrote "
        + ", ".join(out[k] for k in ("mp4", "gif", "still") if k in out)
    )
    return out


if __name__ == "__main__":
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # the repository root
    main()
