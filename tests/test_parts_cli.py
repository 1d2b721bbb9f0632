"""avsn-train and avsn-dataset: a part by name, usage without one, exit 2 on an unknown one."""

from avsn.dataset_cli import main as avsn_dataset
from avsn.registry import DATASET_PARTS, TRAIN_PARTS
from avsn.train_cli import main as avsn_train


def test_usage_lists_the_parts_and_unknown_parts_exit_2(capsys):
    assert avsn_dataset([]) == 0
    assert "{attention, detector}" in capsys.readouterr().out
    assert avsn_train(["nope"]) == 2
    err = capsys.readouterr().err
    assert "unknown part 'nope'" in err and "agent, attention, curriculum, detector" in err


def test_each_part_has_a_main():
    for table in (DATASET_PARTS, TRAIN_PARTS):
        for name in table.names():
            assert callable(table.load(name))
