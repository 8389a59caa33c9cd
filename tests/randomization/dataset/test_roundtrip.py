"""Write -> validate -> read back: what is read equals what was written (tactile exactly)."""

import shutil

import numpy as np
import pytest

from randomization.dataset import layout
from randomization.dataset.reader import ActionChunkDataset, DatasetReader
from randomization.dataset.validate import validate
from randomization.dataset.writer import EpisodeRecord, finalize, shard_is_complete, write_shard

H, W, N = 32, 40, 6
FEATURES = [
    layout.Feature("observation.state", "float32", (7,)),
    layout.Feature("action", "float32", (7,)),
    layout.Feature("observation.tactile.markers", "float32", (N, 2)),
    layout.Feature("phase", "int64", (1,)),
    layout.Feature("observation.images.wrist", "video", (H, W, 3)),
    layout.Feature("observation.tactile.image", "video", (H, W, 3)),
]


def make_episode(i: int, length: int) -> EpisodeRecord:
    rng = np.random.default_rng(i)
    yy, xx = np.mgrid[0:H, 0:W]
    wrist = np.stack([np.stack([(xx * 5 + t * 9) % 255, (yy * 7) % 255, np.full_like(xx, 40 * i % 255)], -1)
                      for t in range(length)]).astype(np.uint8)
    tactile = rng.integers(0, 256, (length, H, W, 3), dtype=np.uint8)  # noise: only lossless survives
    return EpisodeRecord(i, i % 2, f"task {i % 2}", {
        "observation.state": rng.normal(size=(length, 7)).astype(np.float32),
        "action": rng.normal(size=(length, 7)).astype(np.float32),
        "observation.tactile.markers": rng.normal(size=(length, N, 2)).astype(np.float32),
        "phase": rng.integers(0, 5, (length, 1)),
        "observation.images.wrist": wrist,
        "observation.tactile.image": tactile,
    }, {"success": True, "seed": i})


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("ds")
    eps = [make_episode(i, 5 + i) for i in range(5)]
    write_shard(root, 1, eps[2:], FEATURES, 15.0, {})
    write_shard(root, 0, eps[:2], FEATURES, 15.0, {})  # shards may finish in any order
    finalize(root)
    return root, eps


def test_round_trip_is_exact_for_numbers_and_touch(dataset):
    root, eps = dataset
    assert validate(root) == []
    r = DatasetReader(root)
    assert len(r) == sum(e.length for e in eps) and r.info["total_episodes"] == 5
    assert np.array_equal(r._cols["index"], np.arange(len(r)))
    for e in eps:
        got = r.episode(e.episode_index)
        for k in ("observation.state", "action", "observation.tactile.markers", "phase"):
            assert np.array_equal(got[k].reshape(e.frames[k].shape), e.frames[k]), k
        assert np.array_equal(got["observation.tactile.image"], e.frames["observation.tactile.image"])
        # Camera video is lossy H.264: close, not equal.
        assert np.abs(got["observation.images.wrist"].astype(int) - e.frames["observation.images.wrist"]).mean() < 4
        assert r.episode_meta(e.episode_index) == {"success": True, "seed": e.episode_index}
        assert np.array_equal(got["timestamp"], (np.arange(e.length) / 15.0).astype(np.float32))


def test_action_chunks_pad_at_episode_end(dataset):
    root, eps = dataset
    ds = ActionChunkDataset(root, horizon=4)
    e = eps[0]                       # 5 frames: rows 0..4
    item = ds[3]
    assert np.array_equal(item["action"][:2], e.frames["action"][3:5])
    assert np.array_equal(item["action"][2:], np.repeat(e.frames["action"][4:5], 2, 0))
    assert item["action_is_pad"].tolist() == [False, False, True, True]
    assert np.array_equal(item["observation.tactile.image"], e.frames["observation.tactile.image"][3])
    import torch
    batch = torch.utils.data.default_collate([ds[0], ds[7]])
    assert batch["action"].shape == (2, 4, 7)


def test_validate_names_a_truncated_or_modified_file(dataset, tmp_path):
    root, _ = dataset
    for victim, change in (("data", "truncate"), ("video", "flip")):
        copy = tmp_path / f"{victim}-{change}"
        shutil.copytree(root, copy)
        rel = layout.data_path(1) if victim == "data" else layout.video_path("observation.tactile.image", 0)
        p = copy / rel
        blob = bytearray(p.read_bytes())
        if change == "truncate":
            p.write_bytes(blob[: len(blob) // 2])
        else:
            blob[len(blob) // 2] ^= 0xFF
            p.write_bytes(bytes(blob))
        problems = validate(copy)
        assert any(rel in q for q in problems), problems
        assert not shard_is_complete(copy, 1 if victim == "data" else 0)


def test_validate_reports_a_stray_file(dataset, tmp_path):
    root, _ = dataset
    copy = tmp_path / "stray"
    shutil.copytree(root, copy)
    (copy / "data" / "chunk-000" / "file-999.parquet").write_bytes(b"junk")
    assert any("file-999.parquet" in q and "not listed" in q for q in validate(copy))


def test_finalize_is_idempotent(dataset, tmp_path):
    root, _ = dataset
    copy = tmp_path / "again"
    shutil.copytree(root, copy)
    finalize(copy)
    assert validate(copy) == []
    assert (copy / layout.data_path(1)).read_bytes() == (root / layout.data_path(1)).read_bytes()
