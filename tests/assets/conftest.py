"""Fixtures for the asset tests: one temporary cache per session, every asset built once into it."""

from __future__ import annotations

import pytest

import assets


@pytest.fixture(scope="session")
def cache_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("asset_cache")


@pytest.fixture(scope="session")
def built(cache_dir):
    """name -> BuiltAsset for every generated asset, default parameters (cold build, once)."""
    return {name: assets.build_asset(name, cache_dir=cache_dir) for name in assets.ASSETS}
