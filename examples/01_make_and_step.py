"""Make an env, play one controller, read what it did.

    python examples/01_make_and_step.py

An env's action is a whole controller, one flat vector in [-1, 1]^D; one ``step`` simulates the
whole motion and returns its fitness as the reward. Here: a random controller for Mr. Jello's
jump, then the shipped one that the paper's search found.
"""
import gymnasium as gym
import numpy as np

import bsr_gym  # noqa: F401  (registers the BSR/* ids)
from bsr_gym import pretrained

env = gym.make("BSR/MrJelloJump-v0")
print("action space:", env.action_space)                  # Box(-1, 1, (250,)): 10 rules x (1 + 24 springs)

env.reset(seed=0)                                          # Gymnasium's rule: reset before the first step
random_controller = np.random.default_rng(0).uniform(-1, 1, env.action_space.shape)
_, fitness, terminated, truncated, info = env.step(random_controller)
print(f"a random controller: fitness {fitness:.3f}, the lowest mass {info['clearance']:.3f} m off the ground")
assert terminated and not truncated                        # one step is the whole episode

genome = env.unwrapped.genome                              # the vector's layout
print(genome.describe())
controller = genome.decode(random_controller)               # the same controller, readable
first = controller.rules[0]
print(f"its first rule: midpoint {first.t_mid:.2f} s, {len(first.rest_lengths)} spring rest lengths")

jump = pretrained.load("jello-jump")                       # found by CMA-ES, 6,000 evaluations
env.reset(seed=0)
_, fitness, *_ = env.step(jump.x)
print(f"the shipped jump: fitness {fitness:.3f} (recorded {jump.fitness:.3f})")
env.close()
