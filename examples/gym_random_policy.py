"""One episode of rollwalk/WheeledBiped-v0 under a random policy (velocity commands drawn
uniformly from the action box every 20 ms); prints the return and the steps per second.

    pip install "rollwalk[gym]"
    python examples/gym_random_policy.py [--seconds 4] [--seed 0]
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym

import rollwalk.gym  # noqa: F401  (registers rollwalk/WheeledBiped-v0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=4.0, help="episode length [s] (simulated)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    env = gym.make("rollwalk/WheeledBiped-v0", episode_duration_s=args.seconds, max_action=(0.8, 0.1, 0.5))
    env.action_space.seed(args.seed)
    obs, info = env.reset(seed=args.seed)
    total, steps, done = 0.0, 0, False
    start = time.perf_counter()
    while not done:
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        total, steps, done = total + reward, steps + 1, terminated or truncated
    wall = time.perf_counter() - start
    env.close()
    target = info["target_velocity"]
    how = f"fell: {info['fall_reason']}" if terminated else "truncated"
    print(f"target v = ({target[0]:.2f}, {target[1]:.2f}) m/s; {steps} steps, return {total:.2f} ({how})")
    ticks = steps * env.unwrapped.ticks_per_step
    print(f"{steps / wall:.1f} env steps/s ({ticks / wall:.0f} control ticks/s)")


if __name__ == "__main__":
    main()
