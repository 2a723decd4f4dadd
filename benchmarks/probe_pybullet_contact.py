"""Measure PyBullet's ground contact on one of Mr. Jello's point masses: the constants the numba
backend (bsr_gym/sim/mass_spring_numba.py) reproduces.

    python benchmarks/probe_pybullet_contact.py

Prints, from single physics steps of one 0.25 kg sphere of radius 0.02 m on the plane:
- the error reduction: the upward velocity after a step that starts d below the surface, over d / dt;
- the slop: the depth at which that velocity is zero;
- the contact threshold: the highest start above the surface at which a falling mass is caught
  (bisection);
- friction: the tangential velocity lost in one sliding step over mu times the normal one gained.
Compare with CONTACT_ERP, CONTACT_SLOP and CONTACT_THRESHOLD (tests/test_backends.py pins them).
"""
from __future__ import annotations

import numpy as np
import pybullet as p

from bsr_gym.characters import load_character
from bsr_gym.sim.mass_spring_numba import CONTACT_ERP, CONTACT_SLOP, CONTACT_THRESHOLD
from bsr_gym.sim.world import PhysicsConfig, World


class OneMass:
    """One of Mr. Jello's masses, alone on the ground, as MassSpringBody builds it."""

    def __init__(self) -> None:
        self.spec = load_character("mr_jello")
        self.world = World(PhysicsConfig())
        c = self.world.client
        shape = p.createCollisionShape(p.GEOM_SPHERE, radius=self.spec.radius, physicsClientId=c)
        self.id = p.createMultiBody(self.spec.mass, shape, physicsClientId=c)
        p.changeDynamics(self.id, -1, lateralFriction=self.spec.friction, localInertiaDiagonal=(1e6,) * 3,
                         linearDamping=0.0, angularDamping=0.0, restitution=0.0, physicsClientId=c)

    def step(self, gap: float, velocity: tuple[float, float, float]) -> np.ndarray:
        """The velocity after one step from ``gap`` above the surface (negative: below) at ``velocity``."""
        c = self.world.client
        p.resetBasePositionAndOrientation(self.id, (0.0, 0.0, self.spec.radius + gap), (0, 0, 0, 1), physicsClientId=c)
        p.resetBaseVelocity(self.id, velocity, (0.0, 0.0, 0.0), physicsClientId=c)
        p.stepSimulation(physicsClientId=c)
        return np.array(p.getBaseVelocity(self.id, physicsClientId=c)[0])


def measure() -> dict[str, float]:
    mass = OneMass()
    dt, g = mass.world.config.time_step, mass.world.config.gravity
    # from a gap d below the surface the velocity after a step is -erp (d + slop) / dt: a line in d
    v1, v2 = mass.step(-0.002, (0, 0, 0))[2], mass.step(-0.004, (0, 0, 0))[2]
    slope = (v2 - v1) / (-0.002)
    erp, slop = -slope * dt, 0.002 + v1 / slope
    low, high = 0.0, 0.01
    for _ in range(40):
        mid = (low + high) / 2
        free = -1.0 - g * dt
        caught = abs(mass.step(mid, (0, 0, -1.0))[2] - free) > 1e-12
        low, high = (mid, high) if caught else (low, mid)
    sliding = mass.step(-0.001, (1.0, 0.0, 0.0))
    normal = sliding[2] - (0.0 - g * dt)
    friction = (1.0 - sliding[0]) / normal
    mass.world.close()
    return {"erp": erp, "slop": slop, "threshold": low, "friction": friction}


def main() -> None:
    found = measure()
    expected = {"erp": CONTACT_ERP, "slop": CONTACT_SLOP, "threshold": CONTACT_THRESHOLD,
                "friction": load_character("mr_jello").friction}
    for name, value in found.items():
        print(f"{name:10} measured {value:.9g}   numba backend {expected[name]:.9g}")


if __name__ == "__main__":
    main()
