"""The robust-gaits study's script refuses bad input in one line and makes nothing."""
from pathlib import Path

HERE = Path(__file__).resolve().parent


def test_robust_gaits_refuses_bad_input_in_one_line_and_makes_nothing(tmp_path, refuses):
    """A worker count below one or an --out that is a file."""
    out, broken = str(tmp_path / "out"), tmp_path / "a-file"
    broken.write_text("")
    refuses(HERE / "robust_gaits.py", ["--only", "bob-imitated", "--workers", "0", "--out", out], "--workers")
    refuses(HERE / "robust_gaits.py", ["--only", "bob-imitated", "--out", str(broken)], "is a file")
    assert not (tmp_path / "out").exists()
