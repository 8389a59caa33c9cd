"""Damage a copy of a dataset the way the validator must notice: edit one of its JSON metadata files."""

from __future__ import annotations

import json


def edit_json(relpath: str, fn):
    """A function of a dataset folder that applies `fn` to the JSON file `relpath` in it, in place."""
    def go(root):
        p = root / relpath
        data = json.loads(p.read_text())
        fn(data)
        p.write_text(json.dumps(data))
    return go


def edit_info(fn):
    return edit_json("meta/info.json", fn)


def edit_stats(fn):
    return edit_json("meta/stats.json", fn)
