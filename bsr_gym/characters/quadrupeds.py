"""Cujo and Rex, the paper's stable quadrupeds (§2.1, Figures 13 and 14), as data.

Both stand on four straight legs of two rods each (thigh, shin) ending in point feet. Legs swing
fore-aft with theta (about y) and spread sideways with psi (about x). Torques are those of a
dog of about 12 kg: 30 N m at the hips and shoulders, 20 N m at the knees.

- Rex: N = 11 rods: torso, neck-and-head, tail and 4 x 2 leg rods (10 joints, 20 angles), so the
  time-based controller has 2CN - 1 = 87 parameters with C = 4, as in the paper. 12 possible
  contact points: 4 feet, 4 knees, the head, the tail tip and both ends of the torso.
- Cujo: a dog with a flexible back: chest and loins (a spine joint for bounding), head and
  4 x 2 leg rods, also 11 rods. Contacts: 4 feet, 4 knees, the nose, the front of the chest and the rump.
"""
from bsr_gym.characters.articulated import ArticulatedSpec, Rod

LEG, FOOT = 0.22, 0.02  # each leg rod's length, foot contact radius
HIP_Z = 2 * LEG + FOOT  # torso height when standing


def _legs(hips: dict[str, tuple[str, float, float]]) -> list[Rod]:
    """Thigh and shin rods for each hip: name -> (parent rod, x, y)."""
    rods = []
    for name, (parent, x, y) in hips.items():
        rods.append(Rod(f"{name}_thigh", parent, (x, y, HIP_Z), (x, y, HIP_Z - LEG), 0.8, 0.035,
                        theta_limits=(-0.6, 0.6), psi_limits=(-0.15, 0.15), max_torque=30.0, contacts=(1.0,)))
        rods.append(Rod(f"{name}_shin", f"{name}_thigh", (x, y, HIP_Z - LEG), (x, y, FOOT), 0.4, 0.025,
                        theta_limits=(-0.8, 0.8), psi_limits=(-0.1, 0.1), max_torque=20.0, contacts=(1.0,)))
    return rods


REX = ArticulatedSpec(
    name="Rex",
    rods=(
        Rod("torso", None, (0.3, 0.0, HIP_Z), (-0.3, 0.0, HIP_Z), 6.0, 0.08, contacts=(0.0, 1.0)),
        Rod("neck", "torso", (0.3, 0.0, HIP_Z), (0.45, 0.0, HIP_Z + 0.2), 1.0, 0.05, axes=("y", "z"),
            theta_limits=(-0.6, 0.6), psi_limits=(-0.6, 0.6), max_torque=15.0, contacts=(1.0,)),
        Rod("tail", "torso", (-0.3, 0.0, HIP_Z), (-0.6, 0.0, HIP_Z - 0.05), 0.3, 0.03, axes=("y", "z"),
            theta_limits=(-0.6, 0.6), psi_limits=(-0.6, 0.6), max_torque=5.0, contacts=(1.0,)),
        *_legs({"front_left": ("torso", 0.25, 0.12), "front_right": ("torso", 0.25, -0.12),
                "hind_left": ("torso", -0.25, 0.12), "hind_right": ("torso", -0.25, -0.12)}),
    ),
)

CUJO = ArticulatedSpec(
    name="Cujo",
    rods=(
        Rod("chest", None, (0.3, 0.0, HIP_Z), (0.0, 0.0, HIP_Z), 3.5, 0.08, contacts=(0.0,)),
        Rod("loins", "chest", (0.0, 0.0, HIP_Z), (-0.3, 0.0, HIP_Z), 2.5, 0.07, axes=("y", "z"),
            theta_limits=(-0.5, 0.5), psi_limits=(-0.3, 0.3), max_torque=40.0, contacts=(1.0,)),
        Rod("head", "chest", (0.3, 0.0, HIP_Z), (0.45, 0.0, HIP_Z + 0.15), 1.0, 0.05, axes=("y", "z"),
            theta_limits=(-0.6, 0.6), psi_limits=(-0.4, 0.4), max_torque=15.0, contacts=(1.0,)),
        *_legs({"front_left": ("chest", 0.25, 0.12), "front_right": ("chest", 0.25, -0.12),
                "hind_left": ("loins", -0.25, 0.12), "hind_right": ("loins", -0.25, -0.12)}),
    ),
)
