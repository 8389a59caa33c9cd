"""A pytest plugin for tests/scripts/test_mutants.py: with TACSIM_COLLECT_ONLY_FILES set (paths relative
to the rootdir, separated by os.pathsep), collection skips every other test file and every folder that
holds none of them. What it keeps is decided by pytest's own rules (testpaths, python_files, --ignore,
collect_ignore, -m), so a kept test that is not collected would not be collected by `make test` either.
With TACSIM_COLLECT_IDS=FILE it writes the ids collected (after -m/-k deselection) there, one a line,
whatever the verbosity. Without the variables it does nothing.

    TACSIM_COLLECT_ONLY_FILES=tests/a/test_x.py python -m pytest -p tests.scripts.collect_only_files --collect-only
"""

import os
from pathlib import Path


def _keep(config) -> set[Path] | None:
    files = os.environ.get("TACSIM_COLLECT_ONLY_FILES")
    if not files:
        return None
    return {(config.rootpath / f).resolve() for f in files.split(os.pathsep) if f}


def pytest_ignore_collect(collection_path: Path, config):
    keep = _keep(config)
    if keep is None:
        return None
    p = collection_path.resolve()
    if p.is_dir():
        return None if any(p == k or p in k.parents for k in keep) else True
    return None if p in keep or p.suffix != ".py" else True


def pytest_collection_finish(session):
    out = os.environ.get("TACSIM_COLLECT_IDS")
    if out:
        Path(out).write_text("".join(item.nodeid + "\n" for item in session.items))
