"""Result files are written atomically and readable by others as an ordinary open would make them."""

import os
import stat

import numpy as np
import pytest

from marl_highway.experiments.io import write_csv, write_json
from marl_highway.files import write_atomic
from marl_highway.learners import make


@pytest.mark.parametrize("umask", [0o022, 0o077])
def test_written_files_get_the_umasks_permissions_not_mkstemps(tmp_path, umask, monkeypatch):
    import marl_highway.files as files

    monkeypatch.setattr(files, "_UMASK", umask)
    learner = make("sarsa", 6, seed=0)
    learner.learn(np.zeros(8, np.int64), 1, -1.0, np.ones(8, np.int64), 2, False)
    paths = [tmp_path / "a.csv", tmp_path / "b.json", tmp_path / "q.npz", tmp_path / "c.txt"]
    write_csv(paths[0], ["x"], [[1]])
    write_json(paths[1], {"x": 1})
    learner.save(paths[2])
    write_atomic(paths[3], "text")
    for p in paths:
        assert stat.S_IMODE(os.stat(p).st_mode) == 0o666 & ~umask, p
    assert sorted(q.name for q in tmp_path.iterdir()) == sorted(p.name for p in paths)  # no temporary left
