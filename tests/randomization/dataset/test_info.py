"""`tacsim dataset info`: what a dataset holds, a hint when it does not validate, imported data told apart,
and a closed pipe (`| head -1`) without a traceback (issue 33 item 6)."""

import subprocess
import sys

import numpy as np
import pytest

from randomization.dataset import layout
from randomization.dataset.writer import EpisodeRecord, finalize, write_shard
from randomization.factory import GenerateConfig, generate
from tacsim.cli.main import main
from tests.randomization.fake_factory import fake_shards


@pytest.fixture()
def dataset(tmp_path, monkeypatch):
    fake_shards(monkeypatch, {}, [])
    root = tmp_path / "ds"
    generate(GenerateConfig(tasks=("tacsim/PegInHole-v0",), episodes=2, out=str(root)), progress=False)
    return root


def test_a_truncated_dataset_exits_1_with_the_validate_hint(dataset, capsys):
    assert main(["dataset", "info", str(dataset)]) == 0
    capsys.readouterr()
    data = dataset / layout.data_path(0)
    data.write_bytes(data.read_bytes()[:-40])
    assert main(["dataset", "info", str(dataset)]) == 1  # was 0, and nothing said
    out = capsys.readouterr().out
    assert "NOT VALID: 1 problem(s)" in out and f"run `tacsim dataset validate {dataset}`" in out


def test_imported_episodes_are_counted_by_instruction_with_no_success_rate(tmp_path, capsys):
    feats = [layout.Feature("observation.state", "float32", (7,)), layout.Feature("action", "float32", (7,))]
    eps = [EpisodeRecord(i, 0, "insert the plug", {"observation.state": np.zeros((3, 7), np.float32),
                                                     "action": np.zeros((3, 7), np.float32)}, {"success": True})
           for i in range(2)]
    write_shard(tmp_path / "real", 0, eps, feats, 15.0, {"imported_from": "somewhere"})  # as import-real writes
    finalize(tmp_path / "real")
    assert main(["dataset", "info", str(tmp_path / "real")]) == 0
    row = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("insert the plug"))
    assert row.split()[3:6] == ["2", "0", "-"] and "no expert outcome" in row  # was "?" and "100%"


def test_a_closed_pipe_ends_quietly(dataset):
    p = subprocess.Popen([sys.executable, "-m", "tacsim.cli.main", "dataset", "info", str(dataset)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.close()  # the reader is gone before the first line, as `| head -1` is after it
    err = p.stderr.read().decode()
    assert p.wait(timeout=60) == 141 and err == "", err
