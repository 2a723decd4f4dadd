"""The robust-gaits study's script refuses bad input in one line and makes nothing, and every task
starts from a vector its env takes."""
from pathlib import Path

import gymnasium as gym

HERE = Path(__file__).resolve().parent


def test_robust_gaits_refuses_bad_input_in_one_line_and_makes_nothing(tmp_path, refuses):
    """A worker count below one or an --out that is a file."""
    out, broken = str(tmp_path / "out"), tmp_path / "a-file"
    broken.write_text("")
    refuses(HERE / "robust_gaits.py", ["--only", "bob-imitated", "--workers", "0", "--out", out], "--workers")
    refuses(HERE / "robust_gaits.py", ["--only", "bob-imitated", "--out", str(broken)], "is a file")
    assert not (tmp_path / "out").exists()


def test_every_task_starts_from_a_vector_of_its_env():
    """A start file that moved, or one made for another controller kind, is caught here, not hours in."""
    import robust_gaits

    for name, task in robust_gaits.TASKS.items():
        if task.start_from is None or task.seeded_from is not None:
            continue
        env = gym.make(task.env_id, **task.env_kwargs)
        assert robust_gaits.start_vector(task.start_from).shape == env.action_space.shape, name
        env.close()
