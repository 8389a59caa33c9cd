"""Frozen dataclass configs to plain data (dicts, lists, numbers) for YAML and JSON sidecars."""

from __future__ import annotations

import dataclasses
from typing import Any


def to_plain(obj: Any) -> Any:
    """Dataclasses become dicts and tuples lists, recursively; everything else is kept."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (tuple, list)):
        return [to_plain(v) for v in obj]
    return obj
