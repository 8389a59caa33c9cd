"""Where a verb writes: the one check every verb with an `--out` (or `--video`, `--into`) makes before any
work, so that no verb writes into a folder or over a file that tacsim did not create.

A folder is fine when it is missing or empty (files in empty sub-folders: none), or when everything in
it is a name the verb itself writes (`allowed`: a re-run replaces its own files). Verbs whose folder
carries their own marker (generate, eval, experiment) recognise it first and call this for any other.
A single file (a PNG contact sheet, an MP4) is fine when it is missing or carries tacsim's mark
(`MARK`, written by `write_png` and `VideoWriter(mark=True)`): a re-run replaces what tacsim wrote,
never a file of the user's.

It lives in ``assets``, the bottom layer, beside ``assets.files`` (the other file helpers every layer
shares), for the same reason: every verb of every package calls it, the assets verbs (`assets show`)
included, and ``assets`` may not import ``tacsim`` (which imports ``assets`` and loads PyBullet). It
imports the standard library only (PIL and PyAV inside the functions that read or write images), so
a verb that checks its ``--out`` first pays nothing for it.
"""

from __future__ import annotations

from pathlib import Path

# Stored in the PNG text chunk "Software" and the MP4 "comment" tag of the files a verb writes by a name
# the user chose: what `is_tacsim_file` looks for.
MARK = "tacsim"


def _holds_files(p: Path) -> bool:
    return p.is_file() or p.is_symlink() or (p.is_dir() and any(q.is_file() or q.is_symlink() for q in p.rglob("*")))


def check_out_dir(out_dir: str | Path, allowed: tuple[str, ...] = (), writer: str = "tacsim did not write there",
                  flag: str = "--out") -> None:
    """Refuse a folder holding anything but the names in `allowed` (what the verb itself writes, so a
    re-run replaces its own files); a missing or empty folder is fine.

    Args:
        out_dir: the folder the verb will write.
        allowed: top-level names the verb writes there (empty: the folder must be new or empty).
        writer: how the message names whose files they are not ("files <writer>").
        flag: the option that named the folder, for the message.

    Raises:
        ValueError: `out_dir` is a file, or holds other entries (the message names up to five).
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ValueError(f"{flag} {out} is a file, not a folder; name a new or empty folder")
    foreign = sorted(p.name for p in out.iterdir() if p.name not in allowed and _holds_files(p)) if out.is_dir() else []
    if foreign:
        raise ValueError(f"{flag} {out} is not empty: it holds files {writer} ({', '.join(foreign[:5])}"
                         f"{f' and {len(foreign) - 5} more' if len(foreign) > 5 else ''}); name a new or empty "
                         "folder (tacsim never overwrites files it did not write)")


def is_tacsim_file(path: str | Path) -> bool:
    """Whether `path` is a PNG or MP4 that carries tacsim's mark (see MARK)."""
    p = Path(path)
    try:
        if p.suffix.lower() == ".png":
            from PIL import Image
            with Image.open(p) as im:
                return getattr(im, "text", {}).get("Software") == MARK
        if p.suffix.lower() == ".mp4":
            import av
            with av.open(str(p)) as c:
                return c.metadata.get("comment") == MARK
    except Exception:  # unreadable or not what its name says: not ours
        return False
    return False


def check_out_file(path: str | Path, suffixes: tuple[str, ...], flag: str = "--out") -> Path:
    """Refuse an output file name before any work: a wrong suffix, a folder, or an existing file tacsim did
    not write (one it wrote, marked, may be replaced).

    Args:
        path: the file the verb will write.
        suffixes: the accepted suffixes, lower case with the dot (".png", ".mp4").
        flag: the option that named the file, for the message.

    Returns:
        The path.

    Raises:
        ValueError: with what was wrong and what to do.
    """
    p = Path(path)
    if p.suffix.lower() not in suffixes:
        raise ValueError(f"{flag} must end in {' or '.join(suffixes)}, got {p.name}")
    if p.is_dir():
        raise ValueError(f"{flag} {p} is a folder; name a file")
    if p.exists() and not is_tacsim_file(p):
        raise ValueError(f"{flag} {p} exists and tacsim did not write it; name a new file (tacsim never overwrites "
                         "files it did not write)")
    return p


def write_png(path: str | Path, rgb) -> Path:
    """Write an RGB image (H, W, 3 uint8) as a PNG that carries tacsim's mark."""
    import numpy as np
    from PIL import Image, PngImagePlugin
    info = PngImagePlugin.PngInfo()
    info.add_text("Software", MARK)
    p = Path(path)
    Image.fromarray(np.ascontiguousarray(rgb, np.uint8)).save(p, pnginfo=info)
    return p
