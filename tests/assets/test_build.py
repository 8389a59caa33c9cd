"""Cache behaviour: hits are fast and identical, keys follow the parameters, corrupt entries are
detected and rebuilt, killed builds leave nothing half-written, the cache directory is configurable."""

from __future__ import annotations

import dataclasses
import json
import os
import time

import pytest

import assets
from assets.asset_cache import cache_key
from assets.files import sha256_file
from assets.registry import ASSETS


def test_second_build_is_a_fast_cache_hit(built, cache_dir):
    for name, first in built.items():
        t = time.perf_counter()
        again = assets.build_asset(name, cache_dir=cache_dir)
        dt = time.perf_counter() - t
        assert again.cache_hit and dt < 1.0, f"{name}: {dt:.2f} s"
        assert again.directory == first.directory and again.meta["files"] == first.meta["files"]


def test_key_depends_on_params_and_versions(cache_dir):
    spec = ASSETS["peg_round"]
    p = assets.PegParams()
    k0 = cache_key("peg_round", spec, p)
    assert cache_key("peg_round", spec, assets.PegParams()) == k0
    assert cache_key("peg_round", spec, dataclasses.replace(p, clearance_mm=0.3)) != k0
    assert cache_key("peg_square", ASSETS["peg_square"], p) != k0
    newer = dataclasses.replace(spec, generator_version=spec.generator_version + 1)
    assert cache_key("peg_round", newer, p) != k0
    meta = assets.build_asset("peg_round", cache_dir=cache_dir).meta
    assert meta["coacd_version"] and meta["key"] == k0


@pytest.mark.parametrize("damage", ["edit_file", "delete_file", "truncate_meta", "delete_meta"])
def test_corrupt_entry_is_detected_and_rebuilt(tmp_path, damage):
    first = assets.build_asset("peg_square", cache_dir=tmp_path)
    victim = first.directory / "links/peg/collision.obj"
    if damage == "edit_file":
        victim.write_text(victim.read_text().replace("v ", "v 1", 1))
    elif damage == "delete_file":
        victim.unlink()
    elif damage == "truncate_meta":
        meta = first.directory / "meta.json"
        meta.write_text(meta.read_text()[:100])
    else:
        (first.directory / "meta.json").unlink()
    states = {r.name: r.state for r in assets.list_assets(tmp_path)}
    assert states["peg_square"].startswith("corrupt")
    again = assets.build_asset("peg_square", cache_dir=tmp_path)
    assert not again.cache_hit and again.rebuilt_reason.startswith("corrupt")
    assert sha256_file(victim) == first.meta["files"]["links/peg/collision.obj"]
    assert assets.build_asset("peg_square", cache_dir=tmp_path).cache_hit


def test_killed_build_leaves_no_entry(tmp_path, monkeypatch):
    """A build that dies while writing leaves no entry (and no temporary folder) behind."""
    import assets.build as b

    def boom(*_args, **_kw):
        raise KeyboardInterrupt

    monkeypatch.setattr(b, "write_urdf", boom)
    with pytest.raises(KeyboardInterrupt):
        assets.build_asset("peg_round", cache_dir=tmp_path)
    folder = tmp_path / "peg_round"
    assert list(folder.iterdir()) == []
    monkeypatch.undo()
    assert not assets.build_asset("peg_round", cache_dir=tmp_path).cache_hit


def test_stale_temporary_folders_are_swept(tmp_path):
    folder = tmp_path / "peg_round"
    stale = folder / ".tmp-deadbeef-1-00000000"
    stale.mkdir(parents=True)
    (stale / "meta.json").write_text("{")
    old = time.time() - 7200
    os.utime(stale, (old, old))
    built = assets.build_asset("peg_round", cache_dir=tmp_path)
    assert not stale.exists()
    assert [p.name for p in folder.iterdir()] == [built.key]


def test_force_rebuilds(tmp_path):
    a = assets.build_asset("gelsight_fingertip", cache_dir=tmp_path)
    b = assets.build_asset("gelsight_fingertip", cache_dir=tmp_path, force=True)
    assert not b.cache_hit and b.rebuilt_reason == "forced" and b.directory == a.directory


def test_cache_dir_from_environment(tmp_path, monkeypatch):
    monkeypatch.setenv(assets.ENV_CACHE_DIR, str(tmp_path / "env_cache"))
    b = assets.build_asset("peg_square")
    assert b.directory.is_relative_to((tmp_path / "env_cache").resolve())


def test_meta_is_self_describing(built):
    for name, b in built.items():
        meta = json.loads((b.directory / "meta.json").read_text())
        assert meta["name"] == name and meta["params"] == dataclasses.asdict(ASSETS[name].params_cls())
        assert set(meta["files"]) >= {f"{name}.urdf", "visual.obj"}
        assert meta["hull_count"] == sum(link["hull_count"] for link in meta["links"])
        assert all(link["decomposition"] for link in meta["links"])
        assert meta["frame"]
