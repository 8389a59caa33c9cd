"""Files on disk, the way every layer handles them: sha256 of a file, crash-safe writes, the cache root.

These helpers live in ``assets``, the bottom layer, because ``assets`` needs them itself (it hashes and
atomically writes its cache entries) and may not import ``tacsim``: ``tacsim`` imports ``assets``
(the robot, the world and the sensor load built meshes), and importing ``tacsim`` loads PyBullet. From
here every layer above (tacsim, tasks, randomization, policy, experiments) imports them without an
upward arrow. The module uses the standard library only, so importing it stays cheap.
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from pathlib import Path
from typing import Any

# The one cache variable: the root of everything tacsim caches (built assets in ``assets/``, frozen
# policy features in ``policy-features/``).
ENV_CACHE_DIR = "TACSIM_CACHE_DIR"
DEFAULT_CACHE_HOME = Path("~/.cache/tacsim")
# Read before the cache had one variable (it named the root of the feature cache only).
_RETIRED_ENV = "TACSIM_CACHE"


def sha256_file(path: str | os.PathLike, bufsize: int = 1 << 20) -> str:
    """Hex sha256 of a file's bytes, read in ``bufsize`` blocks (memory stays flat for large files)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while chunk := f.read(bufsize):
            h.update(chunk)
    return h.hexdigest()


def fsync_dir(path: Path) -> None:
    """fsync a folder, so that a rename inside it survives a power cut."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_replace(tmp: Path, final: Path) -> None:
    """fsync tmp, rename it over final, fsync the folder: after this, final is whole or old."""
    with open(tmp, "rb+") as f:
        os.fsync(f.fileno())
    os.replace(tmp, final)
    fsync_dir(final.parent)


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` crash-safely: into ``.tmp-<name>`` beside it (creating the folder),
    then `atomic_replace`. A killed write leaves the old file (or none) and a ``.tmp-`` file that the
    next write replaces."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".tmp-{path.name}")
    tmp.write_text(text)
    atomic_replace(tmp, path)


def write_json_atomic(path: Path, obj: Any) -> None:
    """``obj`` as JSON (indent 1, sorted keys) at ``path``, crash-safely (`write_text_atomic`)."""
    write_text_atomic(path, json.dumps(obj, indent=1, sort_keys=True))


def cache_home() -> Path:
    """The root of tacsim's caches: ``$TACSIM_CACHE_DIR``, else ``~/.cache/tacsim``.

    Built assets live in ``<root>/assets`` (``assets.cache_root``), frozen policy features in
    ``<root>/policy-features``. ``$TACSIM_CACHE`` is no longer read (a warning says so when it is set)."""
    env = os.environ.get(ENV_CACHE_DIR)
    if os.environ.get(_RETIRED_ENV) and not env:
        warnings.warn(f"${_RETIRED_ENV} is no longer read; ${ENV_CACHE_DIR} names the root of every tacsim "
                      f"cache (assets/, policy-features/): set it instead", stacklevel=2)
    return Path(env).expanduser() if env else DEFAULT_CACHE_HOME.expanduser()
