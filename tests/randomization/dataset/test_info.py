"""`tacsim dataset info` (and validate): what a dataset holds, a hint when it does not validate, imported data
told apart, a corpus from before issue 30 named, and a closed pipe (`| head -1`) without a traceback (issue 33
item 6)."""

import json
import subprocess
import sys

import numpy as np
import pytest

from randomization.dataset import layout
from randomization.dataset.info import dataset_info
from randomization.dataset.validate import notes, validate
from randomization.dataset.writer import EpisodeRecord, finalize, write_shard
from randomization.factory import GenerateConfig, generate
from tacsim.cli.main import main
from tasks.env import CONTROLLER_TARGET
from tests.randomization.fake_factory import FEATURES, fake_shards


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


STALE = ("made before observation.controller_target was recorded (issue 30): policies cannot train on it (CMP "
         "pre-training can); regenerate it with `tacsim generate` into a new --out")


def test_a_corpus_from_before_issue_30_is_named_but_still_valid(tmp_path, monkeypatch, capsys):
    # A note, not a problem: it is still a LeRobot dataset, and a CMP corpus never reads the target.
    fake_shards(monkeypatch, {}, [], before_issue_30=True)
    old = tmp_path / "old"
    generate(GenerateConfig(tasks=("tacsim/PegInHole-v0",), episodes=2, out=str(old)), progress=False)
    assert main(["dataset", "validate", str(old)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == f"note: meta/info.json: {STALE} (in this folder its old shards count as done)"
    assert json.loads(out[-1]) == {"dir": str(old), "valid": True, "problems": 0, "notes": 1}
    assert main(["dataset", "info", str(old)]) == 0
    out = capsys.readouterr().out
    assert f"note: meta/info.json: {STALE}" in out and "NOT VALID" not in out


def test_a_current_corpus_has_no_note(dataset, capsys):
    assert main(["dataset", "validate", str(dataset)]) == 0
    out = capsys.readouterr().out
    assert "note:" not in out and json.loads(out.splitlines()[-1])["notes"] == 0
    assert dataset_info(dataset)["notes"] == 0


def test_a_corpus_mixing_shards_from_before_and_after_issue_30_does_not_validate(tmp_path):
    # What resuming an old run with new code, or merging an old corpus with a new one, would have made.
    root = tmp_path / "mixed"
    for shard, feats in enumerate((FEATURES, [f for f in FEATURES if f.key != CONTROLLER_TARGET])):
        ep = EpisodeRecord(shard, 0, "do it", {f.key: np.zeros((3, *f.shape), np.float32) for f in feats},
                           {"success": True})
        write_shard(root, shard, [ep], feats, 20.0, {"task": "tacsim/PegInHole-v0"})
    finalize(root)
    problems = validate(root)
    assert len(problems) == 1 and problems[0].startswith(
        "meta/manifests/shard-000001.json: shard(s) [1] were made before observation.controller_target was "
        "recorded (issue 30), shard(s) [0] record it: LeRobot cannot load")
    assert notes(root) == []  # the problem says it; no second line


LOSSY = ("camera video stored lossy (observation.images.wrist: H.264 yuv420p, made before issue 30): what a policy "
         "or CMP trains on differs from the renders it is evaluated on")


def test_a_corpus_with_lossy_camera_video_is_named_but_still_valid(tmp_path, monkeypatch, capsys):
    fake_shards(monkeypatch, {}, [], views=("wrist",), lossy_cameras=True)
    old = tmp_path / "old"
    generate(GenerateConfig(tasks=("tacsim/PegInHole-v0",), episodes=2, out=str(old)), progress=False)
    assert main(["dataset", "validate", str(old)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith(f"note: meta/info.json: {LOSSY}")
    assert json.loads(out[-1]) == {"dir": str(old), "valid": True, "problems": 0, "notes": 1}
    # Declared as it is stored (LeRobot's info.json keys).
    info = json.loads((old / "meta" / "info.json").read_text())["features"]
    assert info["observation.images.wrist"]["info"]["video.pix_fmt"] == "yuv420p"


def test_a_merge_of_lossy_and_lossless_camera_corpora_names_the_lossy_shards_and_declares_them(tmp_path, monkeypatch):
    from randomization.dataset.merge import merge
    for name, lossy in (("old", True), ("new", False)):
        fake_shards(monkeypatch, {}, [], views=("wrist",), lossy_cameras=lossy)
        generate(GenerateConfig(tasks=("tacsim/PegInHole-v0",), episodes=1, out=str(tmp_path / name)),
                 progress=False)
    assert notes(tmp_path / "new") == []
    merge(tmp_path / "m", [tmp_path / "new", tmp_path / "old"])
    assert validate(tmp_path / "m") == []  # LeRobot decodes each file as it is
    (note,) = notes(tmp_path / "m")
    assert note.startswith("meta/manifests/shard-000001.json: shard(s) [1] (1 of 2): " + LOSSY)
    # info.json says what holds for every file of the stream: not lossless (the last shard's word was).
    wrist = json.loads((tmp_path / "m" / "meta" / "info.json").read_text())["features"]["observation.images.wrist"]
    assert wrist["info"]["video.lossless"] is False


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
    # A real recording has no impedance target: not named as a stale tacsim corpus.
    assert notes(tmp_path / "real") == [] and dataset_info(tmp_path / "real")["notes"] == 0


def test_a_closed_pipe_ends_quietly(dataset):
    p = subprocess.Popen([sys.executable, "-m", "tacsim.cli.main", "dataset", "info", str(dataset)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.close()  # the reader is gone before the first line, as `| head -1` is after it
    err = p.stderr.read().decode()
    assert p.wait(timeout=60) == 141 and err == "", err
