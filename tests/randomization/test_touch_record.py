"""The touch record (issue 32, requirement 1): generate stores, in both modes and by default, what the
sensor's optics and markers were given per frame, and from it alone every stored touch frame is
rendered again bit for bit; the files validate, merge, and are checked; --no-touch-record leaves
them out."""

import json
import shutil

import numpy as np
import pyarrow.parquet as pq
import pytest

from randomization import factory
from randomization.dataset import layout
from randomization.dataset import touch_record as tr
from randomization.dataset.lerobot import contract_problems
from randomization.dataset.manifest import file_entry
from randomization.dataset.merge import merge
from randomization.dataset.reader import DatasetReader
from randomization.dataset.validate import validate
from randomization.factory import GenerateConfig, generate
from randomization.specs import RandomizationSpec
from tacsim.gelsight.constants import build_constants
from tacsim.gelsight.record import TouchRecord, render_record

TASK = "tacsim/PegInHole-v0"


def _config(out, **kw):
    # Short failed episodes, kept: the peg is in the grasp from the first frame, so the gel is touched.
    base = dict(tasks=(TASK,), episodes=2, out=str(out), seed=5, shard_size=1, camera_size=32, tactile_scale=0.25,
                spec=RandomizationSpec(dr=("tactile",)), max_steps=12, keep_failures=True)
    return GenerateConfig(**{**base, **kw})


@pytest.fixture(scope="module")
def corpora(tmp_path_factory):
    root = tmp_path_factory.mktemp("touch")
    out = {}
    for mode in ("full", "cmp"):
        cfg = _config(root / mode, mode=mode)
        generate(cfg, progress=False)
        out[mode] = (root / mode, cfg)
    return out


@pytest.mark.parametrize("mode", ["full", "cmp"])
def test_every_stored_touch_frame_renders_again_from_the_record_alone(corpora, mode):
    out, cfg = corpora[mode]
    assert cfg.touch_record  # on by default
    assert validate(out) == [] and contract_problems(out) == []
    info = json.loads((out / "meta" / "info.json").read_text())
    assert info["tacsim_touch_record"] == {"format": tr.RECORD_FORMAT, "path": layout.RECORD_PATH}
    assert not any(k.startswith("record") for k in info["features"])  # not a LeRobot feature
    r = DatasetReader(out)
    assert r.has_touch_record
    touched = 0
    for e in sorted(r.episodes):
        ep, records = r.episode(e), r.touch_records(e)
        const = build_constants(factory.episode_sensor_config(cfg, r.episode_meta(e)["draw"]["values"]))
        assert len(records) == len(ep["observation.tactile.image"])
        for i, rec in enumerate(records):
            f = render_record(rec, const)
            assert np.array_equal(f.image, ep["observation.tactile.image"][i]), (e, i)
            assert np.float32(f.normal_force_n) == np.ravel(ep["observation.tactile.normal_force"])[i]
            if mode == "full":
                assert np.array_equal(f.markers_current.reshape(-1), ep["observation.tactile.markers"][i])
            touched += int(f.in_contact)
            if rec.rendered:
                assert rec.indentation_mm.dtype == np.float32 and rec.indentation_mm.shape == (60, 80)
    assert touched >= 10, touched  # the record is exercised where it matters: frames in contact


def test_no_touch_record_leaves_it_out_and_a_different_choice_is_another_command(tmp_path):
    cfg = _config(tmp_path / "off", episodes=1, max_steps=3, touch_record=False)
    generate(cfg, progress=False)
    out = tmp_path / "off"
    assert validate(out) == [] and not list((out / "record").glob("chunk-*"))  # (record/poses: the pose record)
    assert "tacsim_touch_record" not in json.loads((out / "meta" / "info.json").read_text())
    r = DatasetReader(out)
    assert not r.has_touch_record
    with pytest.raises(tr.TouchRecordError, match="no touch record.*tacsim generate"):
        r.touch_records(0)
    with pytest.raises(ValueError, match="differs in touch_record"):
        generate(_config(out, episodes=1, max_steps=3), progress=False)


def test_merge_carries_the_record_and_validate_checks_it(corpora, tmp_path):
    full, _ = corpora["full"]
    merged = tmp_path / "merged"
    copy = tmp_path / "copy"
    shutil.copytree(full, copy)
    merge(merged, [full, copy])
    assert validate(merged) == []
    a, m = DatasetReader(full), DatasetReader(merged)
    n = len(a.episodes)
    for e in sorted(a.episodes):
        for i, (x, y) in enumerate(zip(a.touch_records(e), m.touch_records(e + n))):
            assert x.noise_index == y.noise_index and np.array_equal(
                x.indentation_mm if x.rendered else 0, y.indentation_mm if y.rendered else 0)
    # A damaged record: its hash fails; a record whose rows do not follow the frames: named.
    rel = layout.record_path(0)
    t = pq.read_table(copy / rel)
    tr.write_record(t.slice(0, t.num_rows - 1), copy / rel)
    problems = validate(copy)
    assert any(p.startswith(f"{rel}:") for p in problems), problems  # size and hash
    mpath = copy / layout.manifest_path(0)
    man = json.loads(mpath.read_text())
    man["files"] = [file_entry(copy, f["path"]) if f["path"] == rel else f for f in man["files"]]
    mpath.write_text(json.dumps(man))  # as if written so: the rows themselves are checked
    assert any(p.startswith(f"{rel}: ") and "rows whose frame_index does not follow the shard's" in p
               for p in validate(copy)), validate(copy)
    stray = tmp_path / "stray"
    shutil.copytree(full, stray)
    shutil.copyfile(stray / rel, stray / "record" / "chunk-000" / "file-999.parquet")
    assert any("file-999.parquet: not listed" in p for p in validate(stray))


def test_records_round_trip_exactly_whatever_they_hold(tmp_path):
    rng = np.random.default_rng(0)
    ind = np.zeros((30, 40), np.float32)
    ind[5:12, 7:30] = rng.random((7, 23), np.float32) * 2
    ind[8, 10] = 0.0  # a hole inside the support
    ind[6, 20] = np.float32(1e-30)  # tiny values and big jumps between bit patterns
    recs = [TouchRecord(False, None, 7),
            TouchRecord(True, np.zeros((30, 40), np.float32), 2),  # touched, nothing penetrates
            TouchRecord(True, ind, 5, (0.1, -0.2), -0.03, 1.25, (0.2, -0.4), (20.5, 8.25))]
    tr.write_record(tr.record_table([recs, recs[::-1]]), tmp_path / "r.parquet")
    back = tr.read_records(tmp_path / "r.parquet")
    assert list(tr.frame_indices(tmp_path / "r.parquet")) == [0, 1, 2, 0, 1, 2]
    for a, b in zip(recs + recs[::-1], back):
        assert (a.rendered, a.noise_index, a.shear_mm, a.twist_rad, a.normal_force_n, a.shear_force_n) == \
            (b.rendered, b.noise_index, b.shear_mm, b.twist_rad, b.normal_force_n, b.shear_force_n)
        assert np.array_equal(a.centre_px, b.centre_px, equal_nan=True)
        assert (a.indentation_mm is None and b.indentation_mm is None) or (
            a.indentation_mm.tobytes() == b.indentation_mm.tobytes())
