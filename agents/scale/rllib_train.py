"""``python -m agents.scale.rllib_train``: train RLlib PPO on a uavtrack env (:func:`agents.scale.rllib.main`)."""

from __future__ import annotations

from .rllib import main

if __name__ == "__main__":
    raise SystemExit(main(prog="python -m agents.scale.rllib_train"))
