"""The controller kinds an articulated env takes (``controller=``): each a factory of its genome
from the figure's spec, the kind's rule count and period (None: its default) and the time step."""
from __future__ import annotations

import functools

from bsr_gym.characters import ArticulatedSpec
from bsr_gym.controllers.foot_placement import FootPlacementGenome, check_biped
from bsr_gym.controllers.sensor_affine import SensorAffineGenome
from bsr_gym.controllers.sensor_bsr import SensorBSRGenome
from bsr_gym.controllers.time_bsr import SymmetricTimeBSRGenome, TimeBSRGenome
from bsr_gym.registry import Registry
from bsr_gym.sim.senses import sense_count

PAPER_STEPS = 1000  # physics steps of the paper's episode (4.17 s at 1/240 s); the period is a fifth of it


def _time_genome(spec: ArticulatedSpec, n_rules: int | None, t_per: float | None, dt: float) -> TimeBSRGenome:
    # the period belongs to the controller, not to the episode: a gait plays on as the same script
    return TimeBSRGenome(n_rules or 4, spec.angle_limits, t_per or PAPER_STEPS * dt / 5)


def _symmetric_time_genome(spec: ArticulatedSpec, n_rules: int | None, t_per: float | None,
                           dt: float) -> SymmetricTimeBSRGenome:
    # two rules a half period: the same script as the paper's four, its second half the first's mirror
    return SymmetricTimeBSRGenome(n_rules or 2, spec.angle_limits, t_per or PAPER_STEPS * dt / 5, spec.mirror_angles())


def _sensor_genome(spec: ArticulatedSpec, n_rules: int | None, t_per: float | None, dt: float,
                   kind: type[SensorBSRGenome] = SensorBSRGenome) -> SensorBSRGenome:
    if t_per is not None:
        raise ValueError("t_per is a setting of the time-based controller; the sensor controllers have no period")
    return kind(n_rules or 10, sense_count(spec), spec.angle_limits)


def _foot_placement_genome(spec: ArticulatedSpec, n_rules: int | None, t_per: float | None,
                           dt: float) -> FootPlacementGenome:
    if n_rules is not None or t_per is not None:
        raise ValueError("controller='foot-placement' is 12 gains: it has no rules (n_rules) and no period (t_per)")
    check_biped(spec)
    return FootPlacementGenome()


# controller kind -> genome factory
CONTROLLERS = Registry("controller", {"time": _time_genome, "time-symmetric": _symmetric_time_genome, "sensor": _sensor_genome,
                                      "sensor-affine": functools.partial(_sensor_genome, kind=SensorAffineGenome),
                                      "foot-placement": _foot_placement_genome})
