"""``train``'s small trips (issue 25): every algorithm listed, a bad learner value named."""

import pytest

from precise_insert.cli import main
from precise_insert.learning.runs import ALGORITHMS
from precise_insert.learning.sb3_config import ALGORITHMS as SB3_ALGORITHMS


def _error(capsys, *args) -> str:
    assert main(list(args)) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    return err


def test_unknown_algorithm_lists_all_nine(tmp_path, capsys):
    err = _error(capsys, "train", "foo", "--steps", "1", "--out", str(tmp_path / "r"))
    names = (*ALGORITHMS, *SB3_ALGORITHMS)
    assert len(names) == 9 and all(repr(n) in err for n in names), err
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize(
    ("setting", "needles"),
    [
        (["--learner-set", "hidden=[64"], ["'hidden'", "'[64'", "not valid JSON"]),
        (["--set", "learner.hidden=[64"], ["'hidden'", "'[64'", "not valid JSON"]),
        (["--set", "learner.hidden=abc"], ["'hidden'", "'abc'", "a list"]),
        (["--set", "learner.tau=fast"], ["'tau'", "'fast'", "a number"]),
        (["--set", "env.termination={\"force_limit\": 8"], ["'termination'", "not valid JSON"]),
    ],
)
def test_bad_learner_value_is_one_line_naming_key_and_value(tmp_path, capsys, setting, needles):
    err = _error(capsys, "train", "td3", "--env", "precise_insert/Insertion-v0", *setting,
                 "--steps", "1", "--out", str(tmp_path / "r"))
    assert all(n in err for n in needles), err
    assert not (tmp_path / "r").exists()
