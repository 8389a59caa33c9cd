"""An experiment folder's marker (`experiment.json`): what was asked for in the folder, with which config
and stage versions.

Read by the runner (which writes the marker), the report and the figures (which rebuild the write-ups
from it), so it sits below all three.
"""

from __future__ import annotations

import json
from pathlib import Path

from experiments import plan as P
from experiments.config import ExperimentConfig, from_dict
from experiments.stages import STAGE_VERSIONS

FORMAT = "tacsim-experiment-1"
MARKER = "experiment.json"


class ExperimentFolderError(ValueError):
    """The --out folder cannot be used (someone else's files, another preset, another runner in it)."""


def read_marker(root: Path) -> dict | None:
    """The folder's marker, or None where it has none; ExperimentFolderError if the file is not one."""
    p = root / MARKER
    if not p.is_file():
        return None
    d = json.loads(p.read_text())
    if d.get("format") != FORMAT:
        raise ExperimentFolderError(f"{p} is not a tacsim experiment folder marker (format {d.get('format')!r})")
    return d


def folder_versions(marker: dict) -> dict:
    """The stage code versions a folder's stages were keyed with (experiments.stages.STAGE_VERSIONS
    when it was made); folders from before they were recorded were all version 1."""
    return dict(marker.get("stage_versions") or {k: 1 for k in STAGE_VERSIONS})


def folder_state(out: str | Path) -> tuple[Path, dict, ExperimentConfig]:
    """(folder, marker, config) of an experiment folder; ExperimentFolderError if it is not one."""
    root = Path(out)
    marker = read_marker(root) if root.is_dir() else None
    if marker is None:
        raise ExperimentFolderError(f"{root} is not an experiment folder (no {MARKER}); run `tacsim experiment run` first")
    return root, marker, from_dict(marker["config"], f"{root / MARKER} config")


def requested(marker: dict) -> dict:
    """{experiment: seeds} asked for in this folder (`all` expanded): the union of the seeds of every
    run into it (a marker's older form stores a count n, seeds 0..n-1)."""
    out: dict = {}
    for name, seeds in marker["experiments"].items():
        for n in P.expand(name):
            out[n] = P.seed_union(out.get(n, ()), seeds)
    return out
