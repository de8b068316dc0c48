"""Safe output: check an output folder before any work, write every file atomically, delete only
what a command wrote, and let one writer at a time into a folder.

A command that fails half-way must leave no half-written file behind: each file is written to a
temporary sibling and moved over its final name only when complete (``os.replace`` is atomic on
one file system). Output folders are checked up front, so a bad ``--out`` fails before an
episode or a training run is spent. Like :mod:`cso_tutorial.settings`, this module imports nothing
else of the package: every layer may use it.

Three guards keep a command from losing what it did not make:

* :class:`ReplacedFolder`: a command that replaces its output folder (``ship-cso``, ``book``)
  records every file it writes in a manifest (:data:`MANIFEST`) and, next time, removes exactly
  those files; a non-empty folder without its manifest is refused before any work.
* :func:`folder_lock`: one writer per folder. A second command writing into a folder that a
  running one holds is refused at once (the lock is the operating system's, so a killed run
  leaves no stale lock behind).
* :func:`check_output_dir` refuses an empty path (which would mean the working directory).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO

#: Free space an output folder must have before a command starts (bytes).
MIN_FREE_BYTES = 50 * 2**20


def check_output_dir(
    path: str | Path, option: str = "--out", min_free: int = MIN_FREE_BYTES
) -> Path:
    """Create ``path`` if needed and make sure files can be written there; return it.

    Raises:
        ValueError: naming ``option`` when ``path`` is empty or an existing file, cannot be
            created, is not writable, or its file system has less than ``min_free`` bytes free.
    """
    if not str(path).strip():
        raise ValueError(f"{option}: an empty path; give a folder name")
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"{option}: {folder} is a file, not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ValueError(
            f"{option}: cannot create folder {folder}: {err.strerror or err}"
        ) from None
    try:
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".write-test-"):
            pass
    except OSError as err:
        raise ValueError(f"{option}: cannot write in {folder}: {err.strerror or err}") from None
    free = shutil.disk_usage(folder).free
    if free < min_free:
        raise ValueError(
            f"{option}: only {free / 2**20:.1f} MiB free in {folder}; "
            f"need at least {min_free / 2**20:.0f} MiB"
        )
    return folder


@contextlib.contextmanager
def atomic_open(path: str | Path, mode: str = "w", **kwargs) -> Iterator[IO]:
    """Open a temporary sibling of ``path`` for writing; on success it replaces ``path``.

    On any exception the temporary file is removed and ``path`` is left as it was.
    ``mode`` is ``"w"`` (text; ``newline``/``encoding`` pass through) or ``"wb"``.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_open: mode must be 'w' or 'wb', got {mode!r}")
    target = Path(path)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; a plain open() would honour umask
    try:
        with os.fdopen(fd, mode, **kwargs) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary sibling of ``path`` (same suffix) for a writer that needs a file name
    (``model.save``, ``shutil.copyfile``, an animation writer); on success it replaces ``path``,
    on any exception it is removed and ``path`` is left as it was."""
    target = Path(path)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.stem}.", suffix=target.suffix)
    os.close(fd)
    os.chmod(tmp, 0o666 & ~_umask())
    try:
        yield Path(tmp)
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_text(path: str | Path, text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically; return the path."""
    with atomic_open(path, "w", encoding=encoding) as fh:
        fh.write(text)
    return Path(path)


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; return the path."""
    with atomic_open(path, "wb") as fh:
        fh.write(data)
    return Path(path)


def atomic_savefig(fig, path: str | Path, **kwargs) -> Path:
    """``fig.savefig`` to ``path`` atomically (the format from the suffix of ``path``)."""
    target = Path(path)
    kwargs.setdefault("format", target.suffix.lstrip(".") or "png")
    with atomic_open(target, "wb") as fh:
        fig.savefig(fh, **kwargs)
    return target


# -- a folder a command replaces: it deletes only what it wrote --------------------------------

#: The manifest a replacing command keeps in its output folder: its name and every file it wrote.
MANIFEST = ".cso-manifest.json"


class ReplacedFolder:
    """An output folder that ``command`` fills anew each run, deleting only its own earlier files.

    The folder must be new, empty, or hold a manifest (:data:`MANIFEST`) written by ``command``;
    anything else is refused at construction, before any work. :meth:`clear` removes exactly the
    files the manifest lists (and the folders that become empty through that); every file written
    afterwards is named to :meth:`add` (or written with :meth:`path`), and :meth:`commit` writes
    the new manifest. A file a user added to the folder is never deleted: it stays beside the new
    output (and a rerun still accepts the folder, whose manifest names the command).

    Args:
        path: The output folder.
        command: The command's name, recorded in the manifest and checked on the next run.
        option: The option that named the folder, for messages.
        keep: Entries of the folder the command manages itself (a cache), never listed or
            counted as foreign.
        inputs: Folders the command reads: the output folder may be none of them, nor inside or
            around one (no command deletes its own input).

    Raises:
        ValueError: the folder is not empty and holds no manifest of ``command`` (naming the
            folder and one file in it), it is or overlaps an input folder, or a
            :func:`check_output_dir` reason.
    """

    def __init__(
        self,
        path: str | Path,
        command: str,
        option: str = "--out",
        keep: tuple[str, ...] = (),
        inputs: tuple[str | Path, ...] = (),
    ) -> None:
        self.command, self.option, self.keep = command, option, set(keep) | {MANIFEST, LOCK}
        folder = Path(path)
        _check_not_an_input(folder, inputs, option)
        self.old = _read_manifest(folder, command, option, self.keep)
        self.folder = check_output_dir(folder, option)
        self.written: list[str] = []

    def clear(self) -> None:
        """Remove every file the previous run's manifest lists, then its emptied folders."""
        for name in self.old:
            target = self.folder / name
            if target.is_file() or target.is_symlink():
                target.unlink()
        parents = {p for name in self.old for p in Path(name).parents if p != Path(".")}
        for sub in sorted(parents, key=lambda p: len(p.parts), reverse=True):
            with contextlib.suppress(OSError):  # not empty: it holds a file the user added
                (self.folder / sub).rmdir()
        self.old = []
        self._write_manifest()  # a stop now leaves a manifest that lists nothing

    def path(self, name: str | Path) -> Path:
        """The path of output file ``name`` (relative), recorded as written; parents created."""
        self.add(name)
        target = self.folder / name
        target.parent.mkdir(parents=True, exist_ok=True)
        return target

    def add(self, name: str | Path) -> None:
        """Record the file or folder ``name`` (relative to the folder) as written by this run; a
        folder records every file under it."""
        target = self.folder / name
        if target.is_dir():
            for sub in sorted(target.rglob("*")):
                if sub.is_file():
                    self.written.append(sub.relative_to(self.folder).as_posix())
        else:
            self.written.append(Path(name).as_posix())

    def commit(self) -> Path:
        """Write the manifest of this run's files; returns its path."""
        return self._write_manifest()

    def _write_manifest(self) -> Path:
        files = sorted(set(self.old) | set(self.written))
        text = json.dumps({"command": self.command, "files": files}, indent=1) + "\n"
        return atomic_write_text(self.folder / MANIFEST, text)


def _check_not_an_input(folder: Path, inputs: tuple[str | Path, ...], option: str) -> None:
    here = folder.resolve()
    for source in inputs:
        there = Path(source).resolve()
        if here == there or there.is_relative_to(here) or here.is_relative_to(there):
            raise ValueError(
                f"{option}: {folder} is, holds or lies inside the input {source}; the command "
                "replaces its output folder, so give a folder apart from its inputs"
            )


def _read_manifest(folder: Path, command: str, option: str, keep: set[str]) -> list[str]:
    """The files listed by ``folder``'s manifest of ``command`` ([] for a new or empty folder)."""
    if not folder.is_dir():
        return []
    foreign = sorted(e.name for e in folder.iterdir() if e.name not in keep)
    manifest = folder / MANIFEST
    if not manifest.is_file():
        if foreign:
            raise ValueError(
                f"{option}: {folder} is not empty (it holds {foreign[0]}) and was not written by "
                f"{command} (no {MANIFEST}); {command} replaces its output folder, so give a new "
                "or empty folder"
            )
        return []
    try:
        meta = json.loads(manifest.read_text(encoding="utf-8"))
        files = meta["files"]
        made_by = meta["command"]
    except (OSError, ValueError, KeyError, TypeError):
        raise ValueError(f"{manifest}: not a manifest (JSON with 'command' and 'files')") from None
    if made_by != command or not isinstance(files, list):
        raise ValueError(
            f"{option}: {folder} was written by {made_by!r}, not {command}; give another folder"
        )
    for name in files:
        if not isinstance(name, str) or Path(name).is_absolute() or ".." in Path(name).parts:
            raise ValueError(f"{manifest}: files: {name!r} is not a path inside the folder")
    return list(files)


# -- one writer per folder ---------------------------------------------------------------------

#: The lock file :func:`folder_lock` holds in a folder while a command writes there.
LOCK = ".cso-lock"
#: Folders this process holds (a nested :func:`folder_lock` of the same folder passes through).
_HELD: dict[Path, int] = {}


@contextlib.contextmanager
def folder_lock(path: str | Path, command: str) -> Iterator[Path]:
    """Hold ``path`` (an existing folder) for ``command``: while it is held, a second
    :func:`folder_lock` on it from another process raises at once instead of writing beside it.

    The lock is an exclusive ``flock`` on :data:`LOCK` inside the folder (``msvcrt.locking`` on
    Windows), released when the block ends or the process dies; the file is removed on release.
    Re-entrant within one process.

    Raises:
        ValueError: another process holds the folder, naming it and the holder's command.
    """
    folder = Path(path).resolve()
    if folder in _HELD:
        _HELD[folder] += 1
        try:
            yield folder
        finally:
            _HELD[folder] -= 1
        return
    lock = folder / LOCK
    fd = _acquire(lock, command)
    _HELD[folder] = 1
    try:
        yield folder
    finally:
        del _HELD[folder]
        with contextlib.suppress(OSError):
            lock.unlink()
        os.close(fd)


def _acquire(lock: Path, command: str) -> int:
    """Open and lock ``lock`` without waiting; the file must still be the one at that path (a
    holder that released it may have just removed it)."""
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666)
        if not _try_lock(fd):
            holder = os.read(fd, 200).decode("utf-8", "replace").strip() or "another command"
            os.close(fd)
            raise ValueError(
                f"{lock.parent}: {holder} is writing into this folder now ({lock.name}); wait "
                "for it to finish or give another folder"
            )
        try:
            same = os.path.samestat(os.fstat(fd), os.stat(lock))
        except FileNotFoundError:
            same = False
        if same:
            os.ftruncate(fd, 0)
            os.write(fd, f"{command} (pid {os.getpid()})".encode())
            return fd
        os.close(fd)


def _try_lock(fd: int) -> bool:
    try:
        import fcntl
    except ImportError:  # Windows
        import msvcrt

        try:
            msvcrt.locking(fd, msvcrt.LK_NBLCK, 1)
        except OSError:
            return False
        return True
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return False
    return True
