"""Output folders that always hold one consistent result, or the previous one.

A command writes its whole set of files into a fresh temporary sibling folder
``.NAME.tmp-XXXXXXXX`` and, only when every file is written, replaces the folder
``NAME`` by that one at once (an atomic exchange of the two folders where the system
has it, Linux ``renameat2(RENAME_EXCHANGE)``, else two renames with signals held
back). Files of the previous set that the new one does not produce (an old
``report.json`` after a plan that failed) go away with the swap; files that swarmplan
did not write (anything not listed in the old ``manifest.json``) are carried over.

Every set gets a run id and a ``manifest.json`` listing the run id and each file with
its size and sha256; ``plan.json`` and ``report.json`` carry the same ``run_id``.
While a set is being written, an advisory lock (``fcntl.flock`` on ``.NAME.lock``
next to the folder) makes a second writer fail at once with :class:`OutputBusy`
rather than mix two results. The folder is checked (creatable, writable, a sane
name) before any work, so a bad ``--out`` costs no solve.
"""

from __future__ import annotations

import contextlib
import ctypes
import datetime as _dt
import errno
import fcntl
import hashlib
import json
import os
import secrets
import shutil
import stat
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from planner import interrupts

__all__ = [
    "CORRIDOR_FILES",
    "FIGURE_FILES",
    "KNOWN_OUTPUTS",
    "MANIFEST",
    "PLAN_FILES",
    "SIMULATION_FILES",
    "OutputBusy",
    "OutputError",
    "OutputSet",
    "OutputWriteError",
    "atomic_output",
    "committed_sets",
    "discard_open_sets",
    "forget_sets",
    "read_manifest",
    "sha256_of",
]

#: The name of the manifest written last into every set.
MANIFEST = "manifest.json"

#: Files of ``swarmplan plan`` (and of the plan step of ``swarmplan run``).
PLAN_FILES = ("plan.csv", "plan.json", "plan.png")

#: Files of ``swarmplan simulate`` (and of the simulation step of ``swarmplan run``).
SIMULATION_FILES = (
    "tracking.csv",
    "robots.npz",
    "ensemble.npz",
    "report.json",
    "tracking.png",
    "robots.png",
    "animation.gif",
)

#: Files of ``swarmplan corridor``.
CORRIDOR_FILES = ("corridor.png", "corridor.json")

#: Files of ``swarmplan figures``.
FIGURE_FILES = ("fig2.png", "fig3.png", "fig4.png")

#: Every file name a swarmplan command writes (docs/outputs.md describes each); a
#: folder without a manifest (from an older version) has these names replaced and
#: every other file carried over.
KNOWN_OUTPUTS = (*PLAN_FILES, *SIMULATION_FILES, *CORRIDOR_FILES, *FIGURE_FILES, MANIFEST)

_RENAME_EXCHANGE = 2
_AT_FDCWD = -100
_opened: list[OutputSet] = []  # every set opened in this process, until forget_sets()


class OutputError(Exception):
    """The output folder cannot be used; the message is one line naming ``--out``."""


class OutputBusy(OutputError):
    """Another process is writing the same output folder (its lock is held)."""


class OutputWriteError(OutputError):
    """Writing the new set failed (e.g. a full disk); the folder was left as it was."""


def sha256_of(path: str | os.PathLike[str]) -> str:
    """The hex sha256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def read_manifest(folder: str | os.PathLike[str]) -> dict[str, Any] | None:
    """The ``manifest.json`` of a folder as a dict, or None if missing or unreadable."""
    try:
        data = json.loads((Path(folder) / MANIFEST).read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _new_run_id() -> str:
    now = _dt.datetime.now(_dt.UTC).strftime("%Y%m%dT%H%M%SZ")
    return f"{now}-{secrets.token_hex(4)}"


def _stem(name: str) -> str:
    """A short form of a folder name for its lock and temporary siblings."""
    if len(name.encode()) <= 200:
        return name
    return name[:100] + "-" + hashlib.sha256(name.encode()).hexdigest()[:16]


def _exchange(a: Path, b: Path) -> bool:
    """Swap two existing paths atomically; False when the system cannot."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [
        ctypes.c_int,
        ctypes.c_char_p,
        ctypes.c_int,
        ctypes.c_char_p,
        ctypes.c_uint,
    ]
    if renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP):
        return False
    raise OSError(code, os.strerror(code), str(b))


def _kind(path: Path) -> str | None:
    """'dir', 'file', 'other' or None (missing, or not even stat-able), links followed."""
    try:
        mode = os.stat(path).st_mode
    except (OSError, ValueError):
        return None
    if stat.S_ISDIR(mode):
        return "dir"
    return "file" if stat.S_ISREG(mode) else "other"


def _check_target(given: str, target: Path) -> None:
    shown = given if given else "''"
    ancestor = target.parent
    while _kind(ancestor) is None and ancestor.parent != ancestor:
        ancestor = ancestor.parent
    try:
        name_max = os.pathconf(ancestor, "PC_NAME_MAX")
    except (OSError, ValueError):
        name_max = 255
    for part in target.relative_to(ancestor).parts:
        if len(os.fsencode(part)) > name_max:
            raise OutputError(
                f"--out: expected folder names of at most {name_max} bytes, got "
                f"{part[:40]}... ({len(os.fsencode(part))} bytes) in {given}"
            )
    if _kind(ancestor) != "dir":
        raise OutputError(f"--out: expected a folder, got {given} under the file {ancestor}")
    cwd = Path.cwd().resolve()
    resolved = target.resolve()
    if not given or resolved == cwd or resolved in cwd.parents or target.parent == target:
        raise OutputError(
            f"--out: expected a folder of its own, got {shown} (the working folder or one "
            "above it, whose other files would be swept into the output set)"
        )
    kind = _kind(target)
    if kind == "file":
        raise OutputError(f"--out: expected a folder, got the file {given}")
    if kind == "other":
        raise OutputError(f"--out: expected a folder, got the special file {given}")
    if kind == "dir" and not os.access(target, os.W_OK | os.X_OK):
        raise OutputError(f"--out: expected a writable folder, got the read-only {given}")


class OutputSet:
    """One set of output files, written aside and swapped in whole by :meth:`commit`.

    Opening it checks the folder, takes its lock and creates the temporary sibling, so
    every problem with ``--out`` shows before any work. Use it as a context manager:
    leaving the block without :meth:`commit` (an error, an interrupt) discards the
    temporary folder and leaves ``out_dir`` exactly as it was.

    Parameters
    ----------
    out_dir : path
        The output folder (created with its parents if missing; a symbolic link is
        followed). The working folder and its ancestors are refused.
    command : str
        The command writing the set, recorded in the manifest.

    Attributes
    ----------
    path : Path
        The temporary folder to write the files into.
    target : Path
        The absolute output folder.
    given : str
        ``out_dir`` as the user wrote it, for messages.
    run_id : str
        The id stamped on every file of the set.

    Raises
    ------
    OutputError
        The folder cannot be used (a file, read-only, a name too long, the working
        folder, not creatable).
    OutputBusy
        Another process holds the folder's lock.
    """

    def __init__(self, out_dir: str | os.PathLike[str], command: str) -> None:
        self.given = os.fspath(out_dir)
        self.command = command
        self.run_id = _new_run_id()
        self.committed = False
        self._old: Path | None = None
        self._extra: dict[str, Any] = {}
        target = Path(os.path.abspath(self.given)) if self.given else Path.cwd()
        _check_target(self.given, target)
        if os.path.islink(target):
            target = Path(os.path.realpath(target))
        self.target = target
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise OutputError(
                f"--out: cannot create the folder {target.parent}: {err.strerror}"
            ) from None
        stem = _stem(target.name)
        self._lock = self._take_lock(target.parent / f".{stem}.lock")
        try:
            self.path = Path(tempfile.mkdtemp(prefix=f".{stem}.tmp-", dir=target.parent))
        except OSError as err:
            os.close(self._lock)
            raise OutputError(f"--out: cannot write in {target.parent}: {err.strerror}") from None
        _opened.append(self)

    def _take_lock(self, path: Path) -> int:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as err:
            raise OutputError(f"--out: cannot write in {path.parent}: {err.strerror}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as err:
            holder = os.pread(fd, 64, 0).decode(errors="replace").strip() or "?"
            os.close(fd)
            if err.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise OutputBusy(
                    f"--out: {self.given} is being written by another swarmplan (process "
                    f"{holder}); wait for it to finish or choose another folder"
                ) from None
            raise OutputError(f"--out: cannot lock {path}: {err.strerror}") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        return fd

    def __enter__(self) -> OutputSet:
        return self

    def __exit__(self, exc_type: Any, exc: BaseException | None, tb: Any) -> None:
        self.discard()
        if isinstance(exc, OSError) and not isinstance(exc, OutputError):
            raise OutputWriteError(
                f"cannot write the outputs of {self.given}: {exc.strerror or exc}; "
                f"{self.given} left as it was"
            ) from exc

    def note(self, **fields: Any) -> None:
        """Add fields (plain JSON) to the manifest, e.g. ``plan_run_id``."""
        self._extra.update(fields)

    def previous_files(self) -> list[str]:
        """The names swarmplan wrote into ``target`` last time (its manifest, else known names)."""
        if not self.target.is_dir():
            return []
        manifest = read_manifest(self.target)
        if manifest is not None and isinstance(manifest.get("files"), list):
            names = [f.get("name") for f in manifest["files"] if isinstance(f, dict)]
            return [n for n in names if isinstance(n, str)] + [MANIFEST]
        return [n for n in KNOWN_OUTPUTS if (self.target / n).exists()]

    def carry(self, names: Iterable[str]) -> None:
        """Carry these files of the current ``target`` into the new set, byte for byte."""
        for name in names:
            source = self.target / name
            if source.is_file() and not (self.path / name).exists():
                _link_or_copy(source, self.path / name)

    def _carry_foreign(self) -> None:
        if not self.target.is_dir():
            return
        ours = set(self.previous_files())
        for entry in self.target.iterdir():
            if entry.name in ours or (self.path / entry.name).exists():
                continue
            if entry.is_dir() and not entry.is_symlink():
                shutil.copytree(
                    entry, self.path / entry.name, symlinks=True, copy_function=_link_or_copy
                )
            else:
                _link_or_copy(entry, self.path / entry.name)

    def _write_manifest(self) -> None:
        files = []
        for path in sorted(self.path.rglob("*")):
            if path.is_file() and path.name != MANIFEST:
                rel = path.relative_to(self.path).as_posix()
                files.append({"name": rel, "bytes": path.stat().st_size, "sha256": sha256_of(path)})
        from planner import __version__

        data = {
            "run_id": self.run_id,
            "command": self.command,
            "written": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
            "swarmplan_version": __version__,
            **self._extra,
            "files": files,
        }
        (self.path / MANIFEST).write_text(json.dumps(data, indent=1, allow_nan=False) + "\n")

    def commit(self) -> None:
        """Write the manifest and replace ``target`` by the new set at once.

        A signal received before (even one the solver swallowed) raises
        :class:`planner.interrupts.Interrupted` instead, leaving ``target`` as it was.
        """
        if self.committed:
            return
        try:
            self._carry_foreign()
            self._write_manifest()
            mode = self.target.stat().st_mode & 0o7777 if self.target.is_dir() else None
            os.chmod(self.path, 0o777 & ~_umask() if mode is None else mode)
        except OSError as err:
            self.discard()
            raise OutputWriteError(
                f"cannot write the outputs of {self.given}: {err.strerror or err}; "
                f"{self.given} left as it was"
            ) from err
        interrupts.check()
        old: Path | None = None
        with interrupts.deferred():
            if self.target.is_dir():
                if _exchange(self.path, self.target):
                    old = self.path
                else:
                    old = self.target.with_name(self.path.name.replace(".tmp-", ".old-"))
                    os.rename(self.target, old)
                    try:
                        os.rename(self.path, self.target)
                    except OSError:
                        os.rename(old, self.target)
                        raise
            else:
                os.rename(self.path, self.target)
            self.committed = True
            self._old = old
            self.discard()  # the previous set and the lock, still with signals held

    def discard(self) -> None:
        """Remove the temporary folder (or, once committed, the previous set); unlock."""
        if not self.committed:
            shutil.rmtree(self.path, ignore_errors=True)
        elif self._old is not None:
            shutil.rmtree(self._old, ignore_errors=True)
            self._old = None
        self._release()

    def _release(self) -> None:
        if self._lock >= 0:
            os.close(self._lock)
            self._lock = -1


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _link_or_copy(source: str | os.PathLike[str], dest: str | os.PathLike[str]) -> None:
    if os.path.islink(source):
        os.symlink(os.readlink(source), dest)
        return
    try:
        os.link(source, dest)
    except OSError:
        shutil.copy2(source, dest)


def discard_open_sets() -> list[OutputSet]:
    """Discard every set opened since :func:`forget_sets` and not committed; returns them.

    After an interrupt this removes any temporary folder a clean-up cut short, and
    tells which folders were left as they were.
    """
    sets = [s for s in _opened if not s.committed]
    for s in sets:
        s.discard()
    return sets


def committed_sets() -> list[OutputSet]:
    """The sets committed since :func:`forget_sets`."""
    return [s for s in _opened if s.committed]


def forget_sets() -> None:
    """Start a new command: forget the sets opened so far (they stay as they are)."""
    _opened.clear()


@contextlib.contextmanager
def atomic_output(out_dir: str | os.PathLike[str], command: str = "swarmplan") -> Iterator[Path]:
    """Write a whole output set into a temporary folder and swap it in on success.

    A shorthand for :class:`OutputSet` when the caller needs only the folder.

    Parameters
    ----------
    out_dir : path
        The output folder; created (with its parents) if missing.
    command : str
        Recorded in the manifest.

    Yields
    ------
    Path
        The temporary folder; the files written there become the folder's set.

    Notes
    -----
    On an exception inside the block the temporary folder is deleted, ``out_dir`` is
    not touched, and the exception propagates.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> root = pathlib.Path(tempfile.mkdtemp())
    >>> with atomic_output(root / "run") as tmp:
    ...     _ = (tmp / "plan.json").write_text("{}")
    >>> sorted(p.name for p in (root / "run").iterdir())
    ['manifest.json', 'plan.json']
    """
    with OutputSet(out_dir, command) as out:
        yield out.path
        out.commit()
