"""Mr. Jello: a cube of 8 point masses and 24 springs (paper §3, Figure 5).

Why these constants: a 0.5 m cube of 2 kg (0.25 kg a corner) on 100 N/m springs sags about 3 %
under his own weight and wobbles visibly, a jelly rather than a trampoline. Rest lengths move
within ±25 % of natural and follow their targets with a 0.1 s lag, so no spring snaps to a new
length in one step. Measured with these values (200-evaluation scans, see docs/envs.md): random
controllers clear the ground by 4 cm on average in the jump task, while a search of a few hundred
evaluations reaches about 0.4 m; stiffer, faster springs (150 N/m, 60 ms) let random controllers
already hop 12 cm, so the search had little left to find.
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
    edge_stiffness=100.0,
    edge_damping=1.0,
    cross_stiffness=100.0,
    cross_damping=1.0,
    rest_range=0.25,
    actuation_tau=0.1,
    friction=0.8,
    side=SIDE,
)
