"""One registry shape: adding refuses a taken name, a lookup of a missing name names the valid ones,
and every registry of the suite is one."""
import pytest

from bsr_gym.registry import Registry


def test_register_adds_once_and_refuses_a_taken_name():
    colors = Registry("color", {"red": 1})
    assert colors.register("green", 2) == 2 and colors.register("green", 2) == 2  # the same value again: fine

    @colors.register("blue")
    def blue():
        return 3

    assert colors.lookup("blue") is blue and list(colors) == ["red", "green", "blue"]
    with pytest.raises(ValueError, match="color 'red' is already registered"):
        colors.register("red", 5)
    assert colors["red"] == 1


def test_a_lookup_of_a_missing_name_names_the_valid_ones():
    engines = Registry("backend", {"pybullet": 1, "mujoco": 2}, note=" (numba: the lattices only)")
    with pytest.raises(ValueError, match=r"^unknown backend 'numba'; valid: pybullet, mujoco \(numba: the lattices only\)$"):
        engines.lookup("numba")
    with pytest.raises(ValueError, match="unknown backend"):
        engines.lookup(["not", "hashable"])
    odd = Registry("number", {"one": 1, "two": 2, "three": 3})
    assert odd.valid(lambda n: n % 2) == ["one", "three"]
    with pytest.raises(ValueError, match="unknown number 'two'; valid: one, three$"):
        odd.lookup("two", among=lambda n: n % 2)


def test_every_registry_of_the_suite_is_a_registry():
    from bsr_gym import metrics, pretrained
    from bsr_gym.characters import files
    from bsr_gym.envs import articulated, mr_jello, policy_search
    from bsr_gym.optimizers import base
    from bsr_gym.optimizers.agents import agent_presets
    from bsr_gym.optimizers.searches import mutation
    from bsr_gym.tasks import TASKS

    for registry in (TASKS, articulated.CONTROLLERS, articulated.ENGINES, mr_jello.ENGINES, policy_search.POLICIES,
                     pretrained.SEQUENCES, metrics.BAR_SETS, files.KINDS, mutation.MUTATIONS, base._REGISTRY,
                     agent_presets.PRESETS):
        assert isinstance(registry, Registry) and registry, registry


def test_bsr_gym_list_reads_every_registry(capsys):
    from bsr_gym import cli, optimizers
    from bsr_gym.envs import articulated, policy_search
    from bsr_gym.tasks import TASKS

    assert cli.main(["list"]) == 0
    out = capsys.readouterr().out
    lines = {line.split(":", 1)[0]: line for line in out.splitlines() if ":" in line}
    assert all(f"{name} (" in lines["tasks"] for name in TASKS)
    assert all(name in lines["controllers (rods, robots)"] for name in articulated.CONTROLLERS)
    assert all(name in lines["optimizers"] for name in optimizers.available())
    assert "linear, mlp" in lines["policies (BSR/<Env>Policy-v0, -v1"] and set(policy_search.POLICIES) == {"linear", "mlp"}
