"""Bob the Biped (paper §2.2, Figure 15): a 62 kg humanoid of 11 rods on two point feet.

Pelvis (the root), torso, head, two-part arms and legs: 10 joints, 20 angles. With no ankles and
no feet, only two contact points (the point feet) touch the ground, so standing still is impossible and a
walk is more like stilt-walking (the paper's footnote 3): deliberately unstable. Torques are
those of a strong adult: 150 N m at hips and waist, 120 N m at knees, 40 and 20 N m at shoulders
and elbows.

He starts with a gentle push forward, 0.2 m/s: with his joints holding the rest pose he would
otherwise balance on his two point feet for ever, a perfect symmetry no real stilt-walker has.
Pushed and left alone he topples in 1.1 s, so every controller is judged on catching himself.
"""
from bsr_gym.characters.articulated import ArticulatedSpec, Rod

THIGH = SHIN = 0.4
FOOT = 0.02
HIP_Z = THIGH + SHIN + FOOT


def _limb(side: str, y: float) -> list[Rod]:
    return [
        Rod(f"{side}_thigh", "pelvis", (0.0, y, HIP_Z), (0.0, y, HIP_Z - THIGH), 7.0, 0.06,
            theta_limits=(-1.0, 0.6), psi_limits=(-0.3, 0.3), max_torque=150.0),
        Rod(f"{side}_shin", f"{side}_thigh", (0.0, y, HIP_Z - THIGH), (0.0, y, FOOT), 4.0, 0.045,
            theta_limits=(0.0, 1.4), psi_limits=(-0.1, 0.1), max_torque=120.0, contacts=(1.0,)),
    ]


def _arm(side: str, y: float) -> list[Rod]:
    shoulder = HIP_Z + 0.48
    return [
        Rod(f"{side}_upper_arm", "torso", (0.0, y, shoulder), (0.0, y, shoulder - 0.3), 2.0, 0.04,
            theta_limits=(-1.2, 1.2), psi_limits=(-0.5, 0.5), max_torque=40.0),
        Rod(f"{side}_forearm", f"{side}_upper_arm", (0.0, y, shoulder - 0.3), (0.0, y, shoulder - 0.58), 1.5, 0.035,
            theta_limits=(-1.5, 0.0), psi_limits=(-0.2, 0.2), max_torque=20.0),
    ]


BOB = ArticulatedSpec(
    name="Bob the Biped",
    rods=(
        Rod("pelvis", None, (0.0, 0.1, HIP_Z), (0.0, -0.1, HIP_Z), 8.0, 0.1),
        Rod("torso", "pelvis", (0.0, 0.0, HIP_Z), (0.0, 0.0, HIP_Z + 0.5), 20.0, 0.12,
            theta_limits=(-0.5, 0.5), psi_limits=(-0.3, 0.3), max_torque=150.0),
        Rod("head", "torso", (0.0, 0.0, HIP_Z + 0.5), (0.0, 0.0, HIP_Z + 0.72), 5.0, 0.09, axes=("y", "z"),
            theta_limits=(-0.5, 0.5), psi_limits=(-0.8, 0.8), max_torque=20.0),
        *_limb("left", 0.1), *_limb("right", -0.1),
        *_arm("left", 0.2), *_arm("right", -0.2),
    ),
    fall_height=0.6,
    start_velocity=(0.2, 0.0, 0.0),
)
