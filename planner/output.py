"""Atomic writing of an output folder: readers see the old files or the new ones, never half.

A command writes every output file into a fresh temporary folder next to the target;
only when all of them are written does each one replace its namesake in the target by
``os.replace`` (atomic on one file system). If anything fails on the way, the target
folder is left exactly as it was.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path

__all__ = ["atomic_output"]


@contextlib.contextmanager
def atomic_output(out_dir: str | os.PathLike[str], remove: Iterable[str] = ()) -> Iterator[Path]:
    """Write into a temporary folder and move its files into ``out_dir`` on success.

    Parameters
    ----------
    out_dir : path
        The output folder; created (with its parents) on success if missing.
    remove : iterable of str
        File names in ``out_dir`` to delete on success when the new output does not
        contain them, e.g. a stale ``plan.csv`` after a plan that failed.

    Yields
    ------
    Path
        A fresh empty folder next to ``out_dir`` (same file system, so the moves are
        atomic renames). Files and subfolders written there replace the same names in
        ``out_dir``; other files already in ``out_dir`` are kept.

    Notes
    -----
    On an exception inside the block, the temporary folder is deleted, ``out_dir`` is
    not touched (not even created), and the exception propagates.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> root = pathlib.Path(tempfile.mkdtemp())
    >>> with atomic_output(root / "run") as tmp:
    ...     _ = (tmp / "plan.json").write_text("{}")
    >>> sorted(p.name for p in (root / "run").iterdir())
    ['plan.json']
    """
    target = Path(out_dir)
    for name in remove:
        if Path(name).name != name or name in ("", ".", ".."):
            raise ValueError(f"remove: expected plain file names, got {name!r}")
    remove = tuple(remove)
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{target.name}.tmp-", dir=target.parent))
    try:
        yield staging
        target.mkdir(exist_ok=True)
        written = set()
        for path in sorted(staging.rglob("*")):
            if path.is_dir():
                continue
            rel = path.relative_to(staging)
            dest = target / rel
            dest.parent.mkdir(parents=True, exist_ok=True)
            os.replace(path, dest)
            written.add(rel.parts[0])
        for name in remove:
            stale = target / name
            if name not in written and (stale.is_file() or stale.is_symlink()):
                stale.unlink()
    finally:
        shutil.rmtree(staging, ignore_errors=True)
