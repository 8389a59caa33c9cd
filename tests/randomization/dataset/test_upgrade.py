"""Format-1 datasets (before the LeRobot contract): validate names the fix, `tacsim dataset upgrade` rewrites
the metadata in place without touching frame data, and the readers read both forms the same.

The old dataset is real old bytes (data/format1, written by the writer of dbcb38e; data/README.md)."""

import hashlib
import json
import shutil
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from assets import files
from randomization.dataset import layout
from randomization.dataset.lerobot import contract_problems
from randomization.dataset.merge import merge
from randomization.dataset.reader import ActionChunkDataset, DatasetReader
from randomization.dataset.upgrade import upgrade
from randomization.dataset.validate import validate
from tacsim.cli.main import main

FORMAT1 = Path(__file__).parent / "data" / "format1"


@pytest.fixture
def old(tmp_path):
    root = tmp_path / "old"
    shutil.copytree(FORMAT1, root)
    return root


def frame_files(root: Path) -> dict[str, str]:
    return {p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for sub in ("data", "videos", "meta/episodes") for p in sorted((root / sub).rglob("*")) if p.is_file()}


def test_the_fixture_is_the_old_form():
    info = json.loads((FORMAT1 / "meta" / "info.json").read_text())
    assert "tacsim_format" not in info and info["fps"] == 20.0
    assert info["features"]["observation.tactile.markers"]["shape"] == [3, 2]
    assert info["features"]["observation.images.wrist"]["names"] is None


def test_validate_reports_the_old_form_with_the_upgrade_command(old):
    problems = validate(old)
    assert len(problems) == 1, problems
    assert problems[0].startswith("meta/info.json: tacsim dataset format 1")
    assert f"tacsim dataset upgrade {old}" in problems[0]


def test_upgrade_rewrites_only_metadata_and_the_result_keeps_the_contract(old, capsys):
    before = frame_files(old)
    info_before = json.loads((old / "meta" / "info.json").read_text())
    assert main(["dataset", "upgrade", str(old)]) == 0
    assert "upgraded from tacsim dataset format 1 to 2" in capsys.readouterr().out
    assert frame_files(old) == before                       # data/, videos/, meta/episodes/ byte for byte
    assert validate(old) == [] and contract_problems(old) == []
    info = json.loads((old / "meta" / "info.json").read_text())
    assert info["tacsim_format"] == layout.TACSIM_FORMAT and info["fps"] == 20 and type(info["fps"]) is int
    assert info["fixture"] == info_before["fixture"]        # what finalize does not derive is kept
    assert info["features"]["observation.tactile.markers"]["shape"] == [6]
    assert info["features"]["observation.tactile.markers"]["names"] == list(layout.xy_names("marker", 3))
    tasks = pq.read_table(old / "meta" / "tasks.parquet")
    assert json.loads(tasks.schema.metadata[b"pandas"])["index_columns"] == ["task"]
    assert tasks.column("task").to_pylist() == ["task 0", "task 1"]
    # The videos' stats come from decoding them: the tactile one is lossless, so they are exact.
    stats = json.loads((old / "meta" / "stats.json").read_text())
    r = DatasetReader(old)
    touch = np.concatenate([r.episode(e)["observation.tactile.image"] for e in sorted(r.episodes)]).reshape(-1, 3) / 255
    assert np.allclose(np.asarray(stats["observation.tactile.image"]["mean"]).reshape(3), touch.mean(0))
    assert stats["observation.tactile.image"]["count"] == [12]
    # A second run has nothing to do.
    assert upgrade(old) == {"dir": str(old), "from_format": 2, "to_format": 2, "upgraded": False}


def test_readers_read_the_old_and_the_upgraded_form_alike(old, tmp_path):
    upgraded = tmp_path / "new"
    shutil.copytree(FORMAT1, upgraded)
    upgrade(upgraded)
    a, b = DatasetReader(old), DatasetReader(upgraded)
    assert (a.format, b.format) == (1, 2)
    assert a.features == {k: v for k, v in b.features.items()}
    assert a.features["observation.tactile.markers"]["shape"] == [6]   # flat in both, as stored
    for i in range(len(a)):
        fa, fb = a.frame(i), b.frame(i)
        assert fa.keys() == fb.keys() and all(np.array_equal(fa[k], fb[k]) for k in fa), i
    ca, cb = ActionChunkDataset(old, horizon=3), ActionChunkDataset(upgraded, horizon=3)
    assert all(np.array_equal(ca[i]["action"], cb[i]["action"]) for i in range(len(ca)))
    from policy.family.data import task_names
    assert task_names(a) == task_names(b) == {0: "task 0", 1: "task 1"}
    from policy.pretrain.data import _task_names
    assert _task_names(a) == _task_names(b) == {0: "task 0", 1: "task 1"}


def test_merge_refuses_an_old_source_with_the_upgrade_command_and_keeps_the_contract(old, tmp_path):
    with pytest.raises(ValueError, match=r"tacsim dataset upgrade .*old"):
        merge(tmp_path / "m1", [old])
    upgrade(old)
    second = tmp_path / "second"
    shutil.copytree(FORMAT1, second)
    upgrade(second)
    out = merge(tmp_path / "m2", [old, second])
    assert out["episodes"] == 6
    assert validate(tmp_path / "m2") == [] and contract_problems(tmp_path / "m2") == []


def test_upgrade_refuses_folders_tacsim_did_not_write(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="not a dataset"):
        upgrade(tmp_path / "empty")
    unfinished = tmp_path / "unfinished"
    shutil.copytree(FORMAT1, unfinished)
    (unfinished / "meta" / "info.json").unlink()
    with pytest.raises(ValueError, match="unfinished generate run .* run the same generate command"):
        upgrade(unfinished)
    other = tmp_path / "lerobot"
    (other / "meta").mkdir(parents=True)
    (other / "meta" / "info.json").write_text(json.dumps({"codebase_version": "v3.0", "robot_type": "so100"}))
    assert main(["dataset", "upgrade", str(other)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "was not written by tacsim (robot_type 'so100'" in err
    assert sorted(p.name for p in (other / "meta").iterdir()) == ["info.json"]   # nothing written


def test_upgrade_refuses_a_damaged_dataset(old):
    p = old / layout.data_path(1)
    p.write_bytes(p.read_bytes()[:100])
    with pytest.raises(ValueError, match=r"is damaged \(data/chunk-000/file-001.parquet: size"):
        upgrade(old)
    assert "tacsim_format" not in json.loads((old / "meta" / "info.json").read_text())


def test_an_interrupted_upgrade_still_reads_as_old_and_the_same_command_finishes_it(old, monkeypatch):
    """info.json, which carries the format marker, is renamed into place last."""
    real = files.atomic_replace

    def crash_on_info(tmp, final):
        if final.name == "info.json":
            raise KeyboardInterrupt
        real(tmp, final)

    monkeypatch.setattr("assets.files.atomic_replace", crash_on_info)
    monkeypatch.setattr("randomization.dataset.writer.atomic_replace", crash_on_info)
    with pytest.raises(KeyboardInterrupt):
        upgrade(old)
    monkeypatch.undo()
    assert validate(old)[0].startswith("meta/info.json: tacsim dataset format 1")
    assert DatasetReader(old).format == 1
    assert upgrade(old)["upgraded"] and validate(old) == []
