"""assets.files (file hash, crash-safe writes, the cache root) and assets.versions: the helpers every layer shares."""

import hashlib
import json

import pytest

import assets
from assets.files import ENV_CACHE_DIR, cache_home, sha256_file, write_json_atomic, write_text_atomic
from assets.versions import package_versions


def test_sha256_file_is_the_sha256_of_the_bytes_whatever_the_block_size(tmp_path):
    p = tmp_path / "blob"
    data = bytes(range(256)) * 5000
    p.write_bytes(data)
    assert sha256_file(p) == sha256_file(p, bufsize=7) == hashlib.sha256(data).hexdigest()


def test_write_json_atomic_writes_sorted_indented_json_and_leaves_no_temporary_file(tmp_path):
    p = tmp_path / "deep" / "er" / "x.json"
    write_json_atomic(p, {"b": 1, "a": [1.5, None]})
    assert p.read_text() == json.dumps({"b": 1, "a": [1.5, None]}, indent=1, sort_keys=True)
    write_text_atomic(p, "replaced")
    assert p.read_text() == "replaced" and [f.name for f in p.parent.iterdir()] == ["x.json"]


def test_one_cache_root_holds_the_asset_cache(tmp_path, monkeypatch):
    monkeypatch.delenv("TACSIM_CACHE", raising=False)
    monkeypatch.setenv(ENV_CACHE_DIR, str(tmp_path))
    assert cache_home() == tmp_path and assets.cache_root() == tmp_path / "assets"
    assert assets.cache_root(tmp_path / "mine") == tmp_path / "mine"
    monkeypatch.delenv(ENV_CACHE_DIR)
    assert cache_home().name == "tacsim" and assets.cache_root() == cache_home() / "assets"


def test_the_retired_cache_variable_warns(tmp_path, monkeypatch):
    monkeypatch.delenv(ENV_CACHE_DIR, raising=False)
    monkeypatch.setenv("TACSIM_CACHE", str(tmp_path))
    with pytest.warns(UserWarning, match="TACSIM_CACHE is no longer read"):
        assert cache_home() != tmp_path


def test_package_versions_names_missing_packages_none_and_keeps_the_callers_keys():
    v = package_versions({"np": "numpy", "nothing": "surely-not-installed-tacsim-x"})
    assert list(v) == ["np", "nothing"] and v["np"].count(".") >= 1 and v["nothing"] is None
    assert package_versions(["numpy"]) == {"numpy": v["np"]}
