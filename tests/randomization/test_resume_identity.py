"""A run's identity is the content of its command, not how the folder is spelled or how many workers
run it (issue 16, item 3); shards written by other package versions are not mixed in."""

import dataclasses
import json
import os

import pytest

from randomization.dataset.validate import validate
from randomization.dataset.writer import list_manifests
from randomization.factory import GenerateConfig, generate

TASK = "tacsim/PegTransfer-v0"


def _config(out, **kw):
    # Two 1-episode shards, a few steps each: the identity logic does not need real demonstrations
    # (the 3-step episodes fail and are kept, flagged).
    return GenerateConfig(tasks=(TASK,), episodes=2, out=str(out), seed=3, shard_size=1, camera_size=32,
                          tactile_scale=0.25, max_steps=3, keep_failures=True, **kw)


def _manifest_mtimes(root):
    return sorted((p.name, p.stat().st_mtime_ns) for p in (root / "meta" / "manifests").glob("*.json"))


@pytest.fixture(scope="module")
def done(tmp_path_factory):
    root = tmp_path_factory.mktemp("ident") / "ds"
    generate(_config(root), progress=False)
    return root


@pytest.mark.parametrize("spelling", ["absolute", "relative", "trailing-slash", "moved"])
def test_another_spelling_of_the_folder_or_worker_count_resumes_it(done, tmp_path, monkeypatch, spelling):
    root = done
    if spelling == "moved":
        moved = tmp_path / "elsewhere"
        os.symlink(root, moved)  # a moved folder is a new path to the same shards
        out = str(moved)
    elif spelling == "relative":
        monkeypatch.chdir(root.parent)
        out = root.name
    elif spelling == "trailing-slash":
        out = str(root) + "/"
    else:
        out = str(root.resolve())
    before = _manifest_mtimes(root)
    summary = generate(dataclasses.replace(_config(out), workers=2), progress=False)
    assert summary["new_episodes"] == 0 and summary["new_frames"] == 0  # nothing re-simulated
    assert _manifest_mtimes(root) == before                              # no shard rewritten
    assert validate(root) == []


def test_a_changed_command_is_still_refused(done):
    with pytest.raises(ValueError, match="different generate command.*differs in seed"):
        generate(dataclasses.replace(_config(done), seed=4), progress=False)


def _copy_with_version(done, tmp_path, key, value):
    """A copy of the dataset whose first shard says it was written with `key` = `value`."""
    import shutil
    copy = tmp_path / "copy"
    shutil.copytree(done, copy)
    m = sorted((copy / "meta" / "manifests").glob("*.json"))[0]
    data = json.loads(m.read_text())
    data["versions"][key] = value
    m.write_text(json.dumps(data))
    assert list_manifests(copy)
    return copy


def test_shards_of_other_package_versions_are_refused(done, tmp_path):
    copy = _copy_with_version(done, tmp_path, "pybullet", "0.0.1")
    with pytest.raises(ValueError, match=r"other package versions or another sensor model: pybullet 0\.0\.1 \(now 3\.2\.7\)"):
        generate(_config(copy), progress=False)


def test_the_dataset_records_its_sensor_model_and_another_one_is_not_mixed_in(done, tmp_path):
    """The sensor YAML's path is in the command (--sensor), its content is not: a changed sensor model
    (an edited YAML, the switch to the calibrated optics) must still stop a resume, and the dataset
    must say which model made its touch (another --sensor: tests/randomization/test_factory_sensor.py)."""
    from tacsim.gelsight.config import sensor_model_id
    info = json.loads((done / "meta" / "info.json").read_text())
    assert info["tacsim_sensor"]["id"] == sensor_model_id()
    assert info["tacsim_sensor"]["config"]["optics"]["calibration"] == "taxim:gelsight_mini"
    assert all(m["versions"]["sensor_model"] == sensor_model_id() for m in list_manifests(done))
    copy = _copy_with_version(done, tmp_path, "sensor_model", "0123456789abcdef")
    with pytest.raises(ValueError, match=r"another sensor model: sensor_model 0123456789abcdef \(now "):
        generate(_config(copy), progress=False)


def test_merge_refuses_datasets_of_two_sensor_models_before_writing(done, tmp_path):
    import shutil

    from randomization.dataset.merge import merge
    other = tmp_path / "other"
    shutil.copytree(done, other)
    info = json.loads((other / "meta" / "info.json").read_text())
    info["tacsim_sensor"]["id"] = "0123456789abcdef"
    (other / "meta" / "info.json").write_text(json.dumps(info))
    with pytest.raises(ValueError, match="different sensor models.*0123456789abcdef"):
        merge(tmp_path / "merged", [done, other])
    assert not (tmp_path / "merged").exists()
    same = merge(tmp_path / "ok", [done])
    assert json.loads((tmp_path / "ok" / "meta" / "info.json").read_text())["tacsim_sensor"]["id"] == \
        json.loads((done / "meta" / "info.json").read_text())["tacsim_sensor"]["id"] and same["episodes"] == 2


def test_a_folder_tacsim_did_not_write_is_never_written_into(tmp_path):
    # A LeRobot dataset uses the same file names as ours: it must come out untouched.
    foreign = tmp_path / "lerobot"
    (foreign / "data" / "chunk-000").mkdir(parents=True)
    (foreign / "data" / "chunk-000" / "file-000.parquet").write_bytes(b"their data")
    (foreign / "meta").mkdir()
    (foreign / "meta" / "info.json").write_text("{}")
    with pytest.raises(ValueError, match=r"holds files of no tacsim dataset \(data, meta\)"):
        generate(_config(foreign), progress=False)
    assert (foreign / "data" / "chunk-000" / "file-000.parquet").read_bytes() == b"their data"
    assert sorted(p.name for p in foreign.rglob("*") if p.is_file()) == ["file-000.parquet", "info.json"]


def test_an_empty_folder_is_taken_and_a_file_refused(tmp_path):
    (tmp_path / "empty").mkdir()
    summary = generate(dataclasses.replace(_config(tmp_path / "empty"), episodes=1), progress=False)
    assert summary["out"] == str(tmp_path / "empty")
    (tmp_path / "afile").write_text("x")
    with pytest.raises(ValueError, match="is a file, not a folder"):
        generate(_config(tmp_path / "afile"), progress=False)


def test_a_run_killed_before_its_first_shard_is_still_ours_and_only_the_same_command_resumes(tmp_path):
    from randomization.output_folder import claim_out_dir
    root = tmp_path / "early"
    claim_out_dir(_config(root))                     # what a run does before simulating anything
    (root / "data" / "chunk-000").mkdir(parents=True)
    (root / "data" / "chunk-000" / ".tmp-file-000.parquet").write_bytes(b"half a shard")  # killed mid-write
    with pytest.raises(ValueError, match="differs in seed"):
        generate(dataclasses.replace(_config(root), seed=9), progress=False)
    generate(dataclasses.replace(_config(root), episodes=2), progress=False)
    assert validate(root) == []
    assert not list(root.rglob(".tmp-*"))


def test_an_out_that_cannot_be_made_is_one_clear_error(tmp_path):
    (tmp_path / "afile").write_text("x")
    with pytest.raises(ValueError, match="cannot write --out .*choose a writable folder"):
        generate(_config(tmp_path / "afile" / "sub"), progress=False)
