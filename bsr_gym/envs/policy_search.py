"""Neural policies for the per-step twins, searched as one-step envs (neuroevolution, as ARS and OpenAI-ES do).

``BSR/RexWalkPolicy-v0`` is a one-step env whose action is the flat weight vector of a policy
for the twin ``BSR/RexWalkControl-v0``: a step plays one episode of the twin with that policy
acting at every control step, and its reward is the episode's return, which is the one-step
fitness of that motion. So every optimizer of the suite (CMA-ES, the paper's searches, random
search) optimizes a neural policy through the same interface, run folders, workers and resume
as a BSR controller: ``bsr-gym train BSR/RexWalkControl-v0 --optimizer cmaes --policy linear``.

The policies (deterministic, numpy, float64), over the twin's observation ``s`` (its senses,
already normalized to [-1, 1], so no running normalization is needed and a vector's fitness
never changes):

- ``linear``: ``a = clip(a_hold + W s + b, -1, 1)``;
- ``mlp``: ``a = clip(a_hold + W2 tanh(W1 s + b1) + b2, -1, 1)`` with ``hidden`` units (16).

``a_hold`` is the action that commands the start posture, so the zero vector holds the figure
still, as a BSR controller at rest does. The vector is in [-1, 1]^P like every action of the
suite; a layer's weights are that times ``1 / sqrt(fan_in)`` (so a random vector gives outputs of
order one), its biases as they are. The genome's "rules" are the units (a unit's incoming
weights and bias), so the paper's rule mutation changes one unit at a time.
"""
from __future__ import annotations

from typing import Any, Sequence

import gymnasium as gym
import numpy as np
from gymnasium.utils import EzPickle

from bsr_gym.controllers.genome import Genome, ParamKind
from bsr_gym.envs.base import BSREnv
from bsr_gym.registry import Registry
from bsr_gym.scenarios import Scenario

POLICIES = Registry("policy", {"linear": (), "mlp": (16,)})  # name -> hidden layer sizes (``hidden`` overrides the MLP's)


class PolicyGenome(Genome):
    """The weights of a policy with layer sizes ``sizes`` (inputs, hidden..., outputs), unit by unit:
    per unit its incoming weights then its bias."""

    def __init__(self, sizes: tuple[int, ...]) -> None:
        if len(sizes) < 2 or min(sizes) < 1:
            raise ValueError(f"a policy needs an input and an output layer of at least one unit, got sizes {sizes}")
        self.sizes = tuple(int(n) for n in sizes)
        per_unit = [n_in + 1 for n_in, n_out in zip(self.sizes[:-1], self.sizes[1:]) for _ in range(n_out)]
        self.kinds = np.array([ParamKind.WEIGHT.value] * sum(per_unit))
        self.rule_of = np.repeat(np.arange(len(per_unit)), per_unit)

    def sample(self, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
        """Random policies, smaller than the box (ARS and OpenAI-ES start near zero)."""
        shape = (self.size,) if n is None else (n, self.size)
        return rng.uniform(-0.1, 0.1, shape)

    def decode(self, vector: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """(W, b) per layer, W of shape (outputs, inputs), scaled by 1 / sqrt(inputs)."""
        vector = np.asarray(vector, float)
        layers, start = [], 0
        for n_in, n_out in zip(self.sizes[:-1], self.sizes[1:]):
            block = vector[start : start + n_out * (n_in + 1)].reshape(n_out, n_in + 1)
            layers.append((block[:, :n_in] / np.sqrt(n_in), block[:, n_in].copy()))
            start += n_out * (n_in + 1)
        return layers

    def encode(self, layers: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
        blocks = []
        for (weights, bias), n_in, n_out in zip(layers, self.sizes[:-1], self.sizes[1:]):
            if np.shape(weights) != (n_out, n_in) or np.shape(bias) != (n_out,):
                raise ValueError(f"a layer of {n_in} -> {n_out} units needs W ({n_out}, {n_in}) and b ({n_out},)")
            blocks.append(np.column_stack([np.asarray(weights) * np.sqrt(n_in), bias]).ravel())
        return np.concatenate(blocks)


def act(layers: list[tuple[np.ndarray, np.ndarray]], hold: np.ndarray, observation: np.ndarray) -> np.ndarray:
    """The policy's action for one observation (tanh between layers, the last one linear)."""
    h = np.asarray(observation, float)
    for weights, bias in layers[:-1]:
        h = np.tanh(weights @ h + bias)
    weights, bias = layers[-1]
    return np.clip(hold + weights @ h + bias, -1.0, 1.0)


class PolicySearchEnv(BSREnv, EzPickle):
    """A one-step env over the weights of a neural policy for a per-step twin.

    ## Description
    One step plays a whole episode of the twin (``twin``, e.g. ``BSR/RexWalkControl-v0``) with the
    policy the action encodes acting at every control step (48 Hz); the reward is the episode's
    return, equal to the one-step env's fitness of the same motion.

    ## Action Space
    ``Box(-1, 1, (P,), float32)``: the policy's weights and biases (:class:`PolicyGenome`); P is
    (S + 1) A for ``linear`` and (S + 1) H + (H + 1) A for ``mlp`` (S senses, A actions, H hidden).

    ## Observation Space
    ``Box(0, 1, (1,))``, always 0: a one-step episode is decided by the action alone.

    ## Rewards
    The twin's undiscounted episode return (the task's fitness of the motion).

    ## Episode End
    Every step terminates.

    ## Info
    The fitness terms of the motion, ``diverged`` and ``steps`` (simulation steps).

    ## Arguments
    ``twin`` (a per-step twin's id), ``policy`` ("linear", "mlp"), ``hidden`` (the MLP's hidden
    sizes, default (16,)), ``twin_kwargs`` (gym.make keywords of the twin, e.g. ``{"horizon": 10.0}``),
    ``render_mode`` ("rgb_array", "rgb_array_list": the twin's frames, one every 1/30 s or so),
    ``scenarios`` and ``aggregate`` as the one-step envs' (an episode per scenario: its ground,
    start push, horizon and pushes, played through the twin; articulated figures).

    ## Version History
    - v0: initial release.
    """

    def __init__(self, twin: str = "BSR/RexWalkControl-v0", policy: str = "linear", hidden: tuple | list | None = None,
                 twin_kwargs: dict[str, Any] | None = None, render_mode: str | None = None,
                 scenarios: Sequence | None = None, aggregate: str | float = "mean") -> None:
        EzPickle.__init__(self, twin, policy, hidden, twin_kwargs, render_mode, scenarios, aggregate)
        from bsr_gym.envs import CONTROL_SPECS, is_twin

        if not is_twin(twin):
            raise ValueError(f"unknown twin {twin!r}; valid: {', '.join(CONTROL_SPECS)}")
        POLICIES.lookup(policy)
        if hidden is not None and policy == "linear":
            raise ValueError("a linear policy has no hidden layers; hidden= goes with policy='mlp'")
        if "scenarios" in (twin_kwargs or {}):  # the twin would draw one, the same one every evaluation (seed 0)
            raise ValueError("a policy-search env plays its own scenarios=[...] (and aggregate=), an episode each; "
                             "give them to it, not in twin_kwargs")
        layers = tuple(POLICIES[policy] if hidden is None else hidden)
        self.twin = gym.make(twin, render_mode="rgb_array" if render_mode else None, **(twin_kwargs or {})).unwrapped
        sizes = (self.twin.observation_space.shape[0], *layers, self.twin.action_space.shape[0])
        super().__init__(PolicyGenome(sizes), render_mode, scenarios, aggregate)
        self.env_name = f"{twin}[{policy} policy]"
        self.task, self.n_steps, self.policy_kind = self.twin.task, self.twin.n_steps, policy
        self.hold = self.twin.hold_action()
        self._frames_every = max(1, round(self.twin.control_rate / self.metadata["render_fps"]))
        self._motion_frames: list[np.ndarray] = []

    def play(self, vector: np.ndarray, scenario: Scenario | None, timed: bool = False):
        layers, twin = self.genome.decode(vector), self.twin
        twin.timed = timed
        observation, _ = twin.reset(seed=0, options=None if scenario is None else {"scenario": scenario})
        self._motion_frames, k, done = [], 0, False
        while not done:
            if self.render_mode is not None and k % self._frames_every == 0:
                self._motion_frames.append(twin.render())
            observation, _, terminated, truncated, _ = twin.step(act(layers, self.hold, observation))
            done, k = terminated or truncated, k + 1
        return twin._trajectory()

    def summary(self) -> dict[str, Any]:
        return {"steps": int(self.twin.motion.steps)}

    def motion_frames(self) -> list[np.ndarray]:
        return list(self._motion_frames)

    def start_frame(self) -> np.ndarray:
        self.twin.reset(seed=0)
        return self.twin.render()

    def close(self) -> None:
        self.twin.close()
        super().close()
