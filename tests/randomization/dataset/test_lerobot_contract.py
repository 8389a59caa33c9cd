"""The LeRobot v3.0 contract (issue 18), read from the written files as LeRobot documents them.

LeRobot is not imported: each test checks what its loader reads (info.json features, tasks.parquet's
pandas index, stats.json's shapes, the frame columns' Arrow types). `scripts/check_lerobot.sh` checks
the same datasets with the real client.
"""

import json
import shutil

import numpy as np
import pyarrow.parquet as pq
import pytest

from randomization.dataset import layout
from randomization.dataset.lerobot import contract_problems
from randomization.dataset.validate import validate
from randomization.dataset.writer import EpisodeRecord, finalize, write_shard
from tests.randomization.dataset.edits import edit_info, edit_stats
from tests.randomization.dataset.tiny import tiny_features

H, W, N = 32, 40, 4
FEATURES = tiny_features(H, W, N)
INSTRUCTIONS = {0: "insert the peg into the hole", 1: "wipe the plate"}


def episode(i: int, length: int, task: int) -> EpisodeRecord:
    rng = np.random.default_rng(i)
    return EpisodeRecord(i, task, INSTRUCTIONS[task], {
        "observation.state": rng.normal(size=(length, 7)).astype(np.float32),
        "action": rng.normal(size=(length, 7)).astype(np.float32),
        "observation.tactile.markers": rng.normal(size=(length, N, 2)).astype(np.float32),  # (T, N, 2) as the env
        "phase": rng.integers(0, 5, (length, 1)),
        "observation.images.wrist": rng.integers(0, 256, (length, H, W, 3), dtype=np.uint8),
        "observation.tactile.image": rng.integers(40, 200, (length, H, W, 3), dtype=np.uint8),
    }, {"success": True})


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("lerobot")
    eps = [episode(0, 4, 0), episode(1, 5, 1), episode(2, 3, 0)]
    write_shard(root, 0, eps[:2], FEATURES, 20.0, {})
    write_shard(root, 1, eps[2:], FEATURES, 20.0, {})
    finalize(root)
    return root, eps


def info_of(root):
    return json.loads((root / "meta" / "info.json").read_text())


def test_every_video_feature_names_its_axes_and_fps_is_an_int(dataset):
    root, _ = dataset
    info = info_of(root)
    assert type(info["fps"]) is int and info["fps"] == 20
    videos = {k: f for k, f in info["features"].items() if f["dtype"] == "video"}
    assert set(videos) == {"observation.images.wrist", "observation.tactile.image"}
    for f in videos.values():
        assert f["names"] == ["height", "width", "channels"] and f["shape"] == [H, W, 3]
        assert type(f["info"]["video.fps"]) is int and f["info"]["video.fps"] == 20
    assert info["tacsim_format"] == layout.TACSIM_FORMAT and info["codebase_version"] == "v3.0"


def test_tasks_parquet_has_the_task_strings_as_its_pandas_index(dataset):
    """LeRobot reads item["task"] as tasks.iloc[task_index].name: the index of the DataFrame pandas rebuilds."""
    root, _ = dataset
    t = pq.read_table(root / "meta" / "tasks.parquet")
    pandas_meta = json.loads(t.schema.metadata[b"pandas"])
    assert pandas_meta["index_columns"] == ["task"]
    data_columns = [c["name"] for c in pandas_meta["columns"] if c["name"] not in pandas_meta["index_columns"]]
    assert data_columns == ["task_index"]
    rows = t.to_pylist()
    assert [r["task_index"] for r in rows] == [0, 1]              # row i is task i
    assert [r["task"] for r in rows] == [INSTRUCTIONS[0], INSTRUCTIONS[1]]
    assert info_of(root)["total_tasks"] == 2


def test_a_task_with_no_episodes_keeps_its_row(tmp_path):
    """The factory's task indices are positions in --task; a task whose every draw failed has none, yet
    row i must still be task i for the tasks after it."""
    eps = [episode(0, 3, 0)]
    e2 = episode(1, 3, 1)
    e2 = EpisodeRecord(1, 2, "third task", e2.frames, e2.meta)
    write_shard(tmp_path, 0, eps, FEATURES, 20.0, {"task": "peg", "task_index": 0})
    write_shard(tmp_path, 1, [], FEATURES, 20.0, {"task": "wipe", "task_index": 1})
    write_shard(tmp_path, 2, [e2], FEATURES, 20.0, {"task": "third", "task_index": 2})
    finalize(tmp_path)
    rows = pq.read_table(tmp_path / "meta" / "tasks.parquet").to_pylist()
    assert [(r["task_index"], r["task"]) for r in rows] == [(0, INSTRUCTIONS[0]), (1, "wipe"), (2, "third task")]
    assert validate(tmp_path) == []


def test_frame_columns_hold_what_their_features_declare(dataset):
    """A (D,) feature is a list of D numbers per row, (1,) a scalar; nothing is declared 2-D, so LeRobot's
    Sequence / Value features cast from the stored rows (a 2-D declaration over flat rows did not)."""
    root, eps = dataset
    info = info_of(root)
    schema = pq.read_schema(root / layout.data_path(0))
    for key, feat in info["features"].items():
        if feat["dtype"] == "video":
            continue
        assert len(feat["shape"]) == 1, key
        typ = schema.field(key).type
        if feat["shape"] == [1]:
            assert not hasattr(typ, "value_type"), key
        else:
            assert typ.list_size == feat["shape"][0] and not hasattr(typ.value_type, "value_type"), key
    markers = info["features"]["observation.tactile.markers"]
    assert markers["shape"] == [2 * N] and markers["names"][:4] == ["marker_0.x", "marker_0.y", "marker_1.x", "marker_1.y"]
    row = pq.read_table(root / layout.data_path(0)).column("observation.tactile.markers")[1].as_py()
    assert np.allclose(row, eps[0].frames["observation.tactile.markers"][1].reshape(-1))  # x, y interleaved


def test_stats_cover_every_feature_in_its_shape(dataset):
    root, eps = dataset
    info, stats = info_of(root), json.loads((root / "meta" / "stats.json").read_text())
    for key, feat in info["features"].items():
        if key in layout.INDEX_COLUMNS:
            continue
        st = stats[key]
        assert set(st) >= {"min", "max", "mean", "std", "count"}, key
        shape = (3, 1, 1) if feat["dtype"] == "video" else tuple(feat["shape"])
        for k in ("min", "max", "mean", "std"):
            assert np.asarray(st[k]).shape == shape, (key, k)
        assert st["count"] == [sum(e.length for e in eps)]
    for key in ("observation.images.wrist", "observation.tactile.image"):
        frames = np.concatenate([e.frames[key] for e in eps]).reshape(-1, 3) / 255.0
        st = {k: np.asarray(v).reshape(3) for k, v in stats[key].items() if k != "count"}
        assert np.allclose(st["mean"], frames.mean(0)) and np.allclose(st["std"], frames.std(0))
        assert np.allclose(st["min"], frames.min(0)) and np.allclose(st["max"], frames.max(0))
        assert (st["min"] >= 0).all() and (st["max"] <= 1).all()
    markers = np.concatenate([e.frames["observation.tactile.markers"].reshape(e.length, -1) for e in eps])
    assert np.allclose(stats["observation.tactile.markers"]["mean"], markers.mean(0))
    assert np.allclose(stats["observation.tactile.markers"]["std"], markers.std(0), atol=1e-6)


def test_validate_checks_each_contract_point(dataset, tmp_path):
    root, _ = dataset
    assert contract_problems(root) == [] and validate(root) == []

    def broken(edit):
        copy = tmp_path / f"c{len(list(tmp_path.iterdir()))}"
        shutil.copytree(root, copy)
        edit(copy)
        return contract_problems(copy)

    def plain_tasks(copy):
        p = copy / "meta" / "tasks.parquet"
        pq.write_table(pq.read_table(p).replace_schema_metadata(None), p)

    cases = {
        "video names": (edit_info(lambda i: i["features"]["observation.images.wrist"].update(names=None)),
                        "video 'observation.images.wrist' has names None"),
        "float fps": (edit_info(lambda i: i.update(fps=20.0)), "fps 20.0 is not an integer"),
        "2-D markers": (edit_info(lambda i: i["features"]["observation.tactile.markers"].update(shape=[N, 2], names=None)),
                        "declared with shape [4, 2]"),
        "tasks index": (plain_tasks, "not the pandas index named 'task'"),
        "no video stats": (edit_stats(lambda s: s.pop("observation.tactile.image")),
                           "no stats for 'observation.tactile.image'"),
        "flat video stats": (edit_stats(lambda s: s["observation.images.wrist"].update(mean=[0.5, 0.5, 0.5])),
                             "mean has shape [3], the feature's is [3, 1, 1]"),
        "0-255 video stats": (edit_stats(lambda s: s["observation.images.wrist"].update(max=[[[255.0]]] * 3)),
                              "max is not in [0, 1]"),
        "flat markers stats": (edit_stats(lambda s: s["observation.tactile.markers"].update(std=[[0.0, 0.0]] * N)),
                               "std has shape [4, 2], the feature's is [8]"),
    }
    for name, (edit, expected) in cases.items():
        problems = broken(edit)
        assert problems and expected in problems[0], (name, problems)
        # One broken point, one problem (the 2-D declaration also mismatches its stats' shape).
        assert len(problems) == (2 if name == "2-D markers" else 1), (name, problems)


def test_a_2d_numeric_feature_is_refused_with_the_flat_declaration_to_use():
    """LeRobot casts a declared (N, 2) to nested lists; tacsim's flat rows then fail to load
    (ArrowNotImplementedError: Unsupported cast from float to list)."""
    with pytest.raises(ValueError, match=r"declare numeric features flat, e\.g\. \(8,\)"):
        layout.Feature("observation.tactile.markers", "float32", (N, 2))
    with pytest.raises(ValueError, match="3 names for shape"):
        layout.Feature("observation.state", "float32", (7,), ("x", "y", "z"))


def test_the_contract_check_finds_every_point_a_format_1_dataset_breaks():
    """The real old bytes (data/format1, tacsim's writer before issue 18) break each point."""
    from pathlib import Path
    problems = "\n".join(contract_problems(Path(__file__).parent / "data" / "format1"))
    for expected in ("fps 20.0 is not an integer", "video 'observation.images.wrist' has names None",
                     "video 'observation.tactile.image' has names None",
                     "'observation.tactile.markers' is declared with shape [3, 2]",
                     "not the pandas index named 'task'", "no stats for 'observation.images.wrist'",
                     "no stats for 'observation.tactile.image'",
                     "'observation.tactile.markers' min has shape [6], the feature's is [3, 2]"):
        assert expected in problems, expected
