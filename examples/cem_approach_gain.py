"""A short reinforcement-learning loop on the Gymnasium environment: the cross-entropy method (CEM)
tunes a three-gain policy, a = clip(-k_p (x - x*) - k_d v + k_t t1 [in contact], -1, 1), on the tip
position x and velocity v against a point x* 1 cm below the plate's aim point, with a sweep along the
plate's t1 axis once in contact, for the episode's return (the env's reward: wiping progress,
bounces and force tracking, all after contact: sim/env.py; an episode cut before contact returns 0, so
the default runs each to the trial's own end, about 2 minutes for the defaults on a 2-core VM).

    python examples/cem_approach_gain.py --iterations 5 --population 8

Why CEM and no RL library: the libraries a researcher would reach for (Stable-Baselines3, CleanRL,
TorchRL) need PyTorch, about 800 MB of CPU wheels beside the 2.4 GB environment the lock files build;
they are not in the lock. CEM is a few lines of numpy over the same Gymnasium interface, so the loop runs
with the lock. With PyTorch and Stable-Baselines3 installed, `stable_baselines3.PPO("MultiInputPolicy",
gym.make("iiwa_wipe/Wipe-v0"))` takes the same env (its observation is a Dict).
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import iiwa_wipe  # noqa: F401 - registers iiwa_wipe/Wipe-v0


def episode(env, gains: np.ndarray, seed: int, steps: int | None) -> float:
    """The return of one episode under the gains (k_p 1/s, k_d, k_t), from the env's start state for `seed`."""
    obs, _ = env.reset(seed=seed)
    spec = env.unwrapped.base.surface_spec()
    aim = np.asarray(spec.position_m) - 0.01 * spec.rotation[:, 2]  # 1 cm into the plate: it presses
    sweep = spec.rotation[:, 0]
    total, ticks, done = 0.0, 0, False
    while not done and (steps is None or ticks < steps):
        toward = -gains[0] * (obs["tip_pos"] - aim) - gains[1] * obs["tip_vel"]
        action = np.clip(toward + gains[2] * sweep * obs["contact"][0], -1.0, 1.0)
        obs, reward, terminated, truncated, _ = env.step(action)
        total, ticks, done = total + float(reward), ticks + 1, terminated or truncated
    return total


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=5)
    parser.add_argument("--population", type=int, default=8)
    parser.add_argument("--elite", type=int, default=3)
    parser.add_argument("--steps", type=int, default=None, help="ticks an episode at most (default: the trial's end)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    env = gym.make("iiwa_wipe/Wipe-v0")
    mean, std = np.array([2.0, 0.2, 0.1]), np.array([1.0, 0.1, 0.1])
    history = []
    for it in range(args.iterations):
        population = np.abs(mean + std * rng.standard_normal((args.population, 3)))
        returns = np.array([episode(env, g, args.seed + it, args.steps) for g in population])
        elite = population[np.argsort(returns)[-args.elite :]]
        mean, std = elite.mean(axis=0), elite.std(axis=0) + 1e-3
        history.append(float(returns.max()))
        gains = f"k_p {mean[0]:.3f} 1/s, k_d {mean[1]:.3f}, k_t {mean[2]:.3f}"
        print(f"iteration {it}: best return {returns.max():.3f}, mean of the elite: {gains}")
    env.close()
    return {"gains": mean.tolist(), "best_returns": history}


if __name__ == "__main__":
    main()
