"""A random agent on the Gymnasium environment: uniform tip-velocity commands in [-1, 1] (scaled to the
arm's normal speed limit by the env) for one episode, the trial's own end or `--steps` ticks.

    python examples/random_agent.py --seed 0 --steps 200

It prints the return, the ticks run and whether the tool touched the surface. The env is the plate set-up
of Table I (`iiwa_wipe/Wipe-v0`); `gymnasium.make_vec("iiwa_wipe/Wipe-v0", num_envs=N)` runs N at once.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import iiwa_wipe  # noqa: F401 - registers iiwa_wipe/Wipe-v0


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--steps", type=int, default=None, help="at most this many ticks (default: the trial's end)")
    args = parser.parse_args(argv)
    env = gym.make("iiwa_wipe/Wipe-v0")
    env.action_space.seed(args.seed)
    obs, _ = env.reset(seed=args.seed)
    total, ticks, touched, done = 0.0, 0, False, False
    while not done and (args.steps is None or ticks < args.steps):
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        total, ticks, touched = total + float(reward), ticks + 1, touched or bool(obs["contact"][0])
        done = terminated or truncated
    env.close()
    result = {"return": total, "ticks": ticks, "touched": touched, "finite": bool(np.all(np.isfinite(obs["q"])))}
    print(f"random agent, seed {args.seed}: return {total:.3f} over {ticks} ticks; touched: {touched}")
    return result


if __name__ == "__main__":
    main()
