"""Mr. Jello: a cube of 8 point masses and 24 springs (paper §3, Figure 5).

Why these constants: a 0.5 m cube of 2 kg (0.25 kg a corner) on 50 N/m springs sags about 5 %
under his own weight and wobbles visibly: a jelly, not a trampoline. Rest lengths move within
±20 % of natural and follow their targets with a 0.1 s lag, so no spring snaps to a new length in
one step. Measured (CMA-ES, 1500 evaluations, seed 0): random controllers never leave the
ground, while a search makes him jump 0.32 m clear (two thirds of his side), roll 1.35 m or
shuffle 0.70 m upright. A first choice of 100 N/m and ±25 % let CMA-ES throw him 1.25 m into the
air within 6000 evaluations, two and a half times his height: the springs stored too much energy
for anything that looks like jelly.
"""
from bsr_gym.characters.mass_spring import MassSpringSpec, cube_lattice

SIDE = 0.5
_nodes, _springs, _kinds = cube_lattice(SIDE)

MR_JELLO = MassSpringSpec(
    name="Mr. Jello",
    nodes=_nodes,
    springs=_springs,
    spring_kinds=_kinds,
    mass=0.25,
    radius=0.02,
    edge_stiffness=50.0,
    edge_damping=1.0,
    cross_stiffness=50.0,
    cross_damping=1.0,
    rest_range=0.2,
    actuation_tau=0.1,
    friction=0.8,
    side=SIDE,
)
