"""Write -> validate -> read back: what is read equals what was written (tactile exactly)."""

import json
import shutil

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from randomization.dataset import layout
from randomization.dataset.manifest import file_entry
from randomization.dataset.reader import ActionChunkDataset, DatasetReader
from randomization.dataset.validate import validate
from randomization.dataset.video import VideoWriter, read_video
from randomization.dataset.writer import EpisodeRecord, finalize, shard_is_complete, write_shard
from tests.randomization.dataset.edits import edit_info
from tests.randomization.dataset.tiny import tiny_features

H, W, N = 32, 40, 6
FEATURES = tiny_features(H, W, N)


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


# Every kind of file a shard holds, as written into shard 1 (episodes 2, 3, 4: 24 frames).
SHARD_FILES = {
    "frames parquet": layout.data_path(1),
    "episodes parquet": layout.episodes_path(1),   # the last file of the manifest's list
    "camera video": layout.video_path("observation.images.wrist", 1),
    "touch video": layout.video_path("observation.tactile.image", 1),
}


def _copy(dataset, tmp_path, name):
    root, _ = dataset
    copy = tmp_path / name
    shutil.copytree(root, copy)
    return copy


def _truncate(p):
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])


def _flip(p):
    blob = bytearray(p.read_bytes())
    blob[len(blob) // 2] ^= 0xFF  # same size: only the sha256 can tell
    p.write_bytes(bytes(blob))


DAMAGE = {"truncated": (_truncate, "in the manifest (truncated or modified)"),
          "one byte flipped": (_flip, "sha256 differs from the manifest (modified)"),
          "deleted": (lambda p: p.unlink(), ": missing")}


@pytest.mark.parametrize("damage", DAMAGE)
@pytest.mark.parametrize("kind", SHARD_FILES)
def test_validate_names_a_damaged_shard_file(dataset, tmp_path, kind, damage):
    """Each file of a shard, truncated, modified in one byte or deleted, is reported by name and
    makes its shard incomplete (resume rewrites it); the other shard stays complete.

    Injected bugs: a manifest check that skips each shard's last file (the episodes parquet) passed
    every earlier validator test and fails the "episodes parquet" cases here (validate returns []);
    validate comparing sizes only fails the "one byte flipped" cases (scripts/mutants.py
    validate-skips-last-manifest-file, validate-skips-sha256)."""
    copy = _copy(dataset, tmp_path, "damaged")
    rel = SHARD_FILES[kind]
    fn, what = DAMAGE[damage]
    fn(copy / rel)
    problems = validate(copy)
    assert len(problems) == 1 and problems[0].startswith(rel) and what in problems[0], problems
    assert not shard_is_complete(copy, 1) and shard_is_complete(copy, 0)


def _manifest(root, shard):
    return json.loads((root / layout.manifest_path(shard)).read_text())


def _save_manifest(root, shard, m):
    (root / layout.manifest_path(shard)).write_text(json.dumps(m))


def _rewrite(root, rel, write):
    """Replace a file of shard 1 and record the new file in its manifest, as a writer bug would: the
    hashes match, so only the content checks can find what is wrong."""
    write(root / rel)
    m = _manifest(root, 1)
    m["files"] = [file_entry(root, rel) if f["path"] == rel else f for f in m["files"]]
    _save_manifest(root, 1, m)


def _edit_column(name, fn):
    def write(p):
        t = pq.read_table(p)
        col = fn(t.column(name).to_numpy().copy(), t.column("episode_index").to_numpy())
        pq.write_table(t.set_column(t.schema.get_field_index(name), name, pa.array(col)), p)
    return write


def _edit_manifest(fn):
    def damage(root):
        m = _manifest(root, 1)
        fn(m)
        _save_manifest(root, 1, m)
    return damage


def _reversed_in_episode(episode):
    def fn(col, ep):
        sel = ep == episode
        col[sel] = col[sel][::-1]
        return col
    return fn


def _one_frame_short(p):
    short = p.with_name("short.mp4")
    vw = VideoWriter(short, 15.0, H, W, lossless=False)
    for f in read_video(p)[:-1]:
        vw.add(f)
    vw.close()
    short.replace(p)


def _unreadable_parquet(root):
    _rewrite(root, layout.data_path(1), lambda p: p.write_bytes(b"PAR1 not really"))


DATA, CAMERA, TOUCH = layout.data_path(1), SHARD_FILES["camera video"], SHARD_FILES["touch video"]
# case: (damage, the problems validate must report: one substring per problem, and nothing else)
BRANCHES = {
    "info.json missing": (lambda r: (r / "meta" / "info.json").unlink(), ["meta/info.json: missing"]),
    "info.json not JSON": (lambda r: (r / "meta" / "info.json").write_text("{"), ["meta/info.json: not valid JSON"]),
    "other codebase version": (edit_info(lambda i: i.update(codebase_version="v2.1")),
                               ["meta/info.json: codebase_version 'v2.1' != 'v3.0'"]),
    "info lists other shards": (edit_info(lambda i: i.update(shards=[0])),
                                ["meta/info.json: lists shards [0] but meta/manifests has [0, 1]"]),
    "info total frames": (edit_info(lambda i: i.update(total_frames=36)),
                          ["meta/info.json: total_frames 36 != 35 in the shards"]),
    "info total episodes": (edit_info(lambda i: i.update(total_episodes=6)),
                            ["meta/info.json: total_episodes 6 != 5 in the shards"]),
    "manifest deleted": (lambda r: (r / layout.manifest_path(1)).unlink(),
                         ["meta/info.json: lists shards [0, 1] but meta/manifests has [0]",
                          "meta/info.json: total_frames 35 != 11", "meta/info.json: total_episodes 5 != 2",
                          *[f"{rel}: not listed in any shard manifest" for rel in SHARD_FILES.values()]]),
    "manifest frame count": (_edit_manifest(lambda m: m.update(frames=25)),
                             [f"{DATA}: 24 rows, manifest says 25", "meta/info.json: total_frames 35 != 36"]),
    "manifest episode length": (_edit_manifest(lambda m: m["episodes"][0].update(length=8)),
                                [f"{DATA}: episode 2 has 7 frames, manifest says 8"]),
    # The unreadable file alone: info.json's totals are right and not blamed
    # (test_an_unreadable_shard_is_not_blamed_on_info_json).
    "frames parquet unreadable": (_unreadable_parquet, [f"{DATA}: unreadable parquet"]),
    "global index": (lambda r: _rewrite(r, DATA, _edit_column("index", lambda c, ep: c + 1)),
                     [f"{DATA}: global index is not contiguous from 11"]),
    "frame index": (lambda r: _rewrite(r, DATA, _edit_column("frame_index", _reversed_in_episode(3))),
                    [f"{DATA}: episode 3 frame_index is not 0..7"]),
    "timestamps": (lambda r: _rewrite(r, DATA, _edit_column("timestamp", _reversed_in_episode(4))),
                   [f"{DATA}: episode 4 timestamps != frame_index / fps"]),
    "video unreadable": (lambda r: _rewrite(r, TOUCH, lambda p: p.write_bytes(b"\x00\x00\x00\x18ftypmp42 junk")),
                         [f"{TOUCH}: unreadable video"]),
    "video one frame short": (lambda r: _rewrite(r, CAMERA, _one_frame_short),
                              [f"{CAMERA}: 23 frames, the shard has 24"]),
    "stray file": (lambda r: (r / "data" / "chunk-000" / "file-999.parquet").write_bytes(b"junk"),
                   ["data/chunk-000/file-999.parquet: not listed in any shard manifest"]),
}


@pytest.mark.parametrize("case", BRANCHES)
def test_validate_reports_exactly_what_is_wrong(dataset, tmp_path, case):
    """Every check of validate.py, each triggered alone: the global metadata, a damaged manifest, and
    shard files that match their manifest but are wrong inside (what a writer bug would leave: rows,
    index, frame_index, timestamps, a video's frame count). Each reports exactly its problems.

    Injected bugs: validate without its timestamp comparison or without its video frame count (neither
    branch was reached by the earlier tests) fails the "timestamps" / "video one frame short" cases,
    validate returning [] (scripts/mutants.py validate-skips-timestamps, validate-skips-video-frame-count)."""
    copy = _copy(dataset, tmp_path, "bad")
    damage, expected = BRANCHES[case]
    damage(copy)
    problems = validate(copy)
    assert len(problems) == len(expected), problems
    for e in expected:
        assert any(e in p for p in problems), (e, problems)


def test_validate_names_a_truncated_manifest(dataset, tmp_path):
    """Was a JSONDecodeError traceback (list_manifests read every manifest unguarded)."""
    copy = _copy(dataset, tmp_path, "manifest")
    _truncate(copy / layout.manifest_path(1))
    problems = validate(copy)
    assert any(p.startswith(layout.manifest_path(1)) and "not a readable manifest" in p for p in problems), problems
    assert not [p for p in problems if p.startswith("meta/info.json")]  # info.json is not blamed for it


def test_an_unreadable_shard_is_not_blamed_on_info_json(dataset, tmp_path):
    """validate used to `continue` past an unreadable frames parquet before counting the shard's frames
    and episodes, and so reported info.json's correct totals as wrong too."""
    copy = _copy(dataset, tmp_path, "unreadable")
    _unreadable_parquet(copy)
    assert [p for p in validate(copy) if p.startswith("meta/info.json")] == []


def test_a_shard_whose_episodes_all_failed_is_valid(dataset, tmp_path):
    """A shard of failed demonstrations holds a manifest and no files; the dataset stays valid."""
    copy = _copy(dataset, tmp_path, "empty")
    write_shard(copy, 2, [], FEATURES, 15.0, {"failed": [{"episode": 5}]})
    finalize(copy)
    assert validate(copy) == [] and shard_is_complete(copy, 2)
    r = DatasetReader(copy)
    assert r.info["total_shards"] == 3 and len(r) == 35


def test_finalize_is_idempotent(dataset, tmp_path):
    root, _ = dataset
    copy = tmp_path / "again"
    shutil.copytree(root, copy)
    finalize(copy)
    assert validate(copy) == []
    assert (copy / layout.data_path(1)).read_bytes() == (root / layout.data_path(1)).read_bytes()


def test_validate_names_a_missing_folder_as_such(tmp_path):
    # Issue 33 item 7: was "meta/info.json: missing (... run the same generate command to resume)".
    assert validate(tmp_path / "nope") == [f"{tmp_path / 'nope'}: no such folder"]
    (tmp_path / "f").write_text("x")
    assert validate(tmp_path / "f") == [f"{tmp_path / 'f'}: is a file, not a dataset folder"]
