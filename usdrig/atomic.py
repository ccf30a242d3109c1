"""Atomic output files: written beside their targets, flushed, then renamed in as one commit.

Why: a render-farm account reads what usdrig writes while it writes, a disk fills up, a
user presses Ctrl-C, two pipeline jobs write the same rig. So every output

- gets the mode a plain file write gives (0666 & ~umask), also when it replaces a file;
- is written to a hidden temporary in its own folder (created when missing: the one
  folder rule for every command), flushed to disk (fsync) and only then renamed;
- is committed with the others of its command as a unit: earlier targets that a later
  failed rename would leave new are put back, and writers of several files (the last
  of which is the switch: a rig's root layer) take an advisory lock beside it, so
  concurrent writers follow one another;
- leaves nothing behind on failure, SIGTERM, SIGHUP or Ctrl-C (the handlers are in
  place while a writer is open; the signal then takes its usual course);
- is written through a symbolic link (the file it points to changes, the link stays),
  and never onto an input (compared by real path).

Bad output paths (control characters, a name or path longer than the file system takes,
a folder that is a file) and OS failures (a full disk) are one-line UsdrigErrors naming
the file. This module knows nothing of USD; layers.AtomicWriter adds USD layers.
"""
from __future__ import annotations

import contextlib
import errno
import hashlib
import os
import secrets
import signal
import threading
from pathlib import Path
from typing import Callable

from .errors import UsdrigError

try:
    import fcntl
except ImportError:  # Windows: no flock; writers there do not take turns
    fcntl = None

_CLOEXEC = getattr(os, "O_CLOEXEC", 0)

SIGNALS = tuple(getattr(signal, name) for name in ("SIGTERM", "SIGHUP", "SIGINT") if hasattr(signal, name))
NAME_MAX, PATH_MAX = 255, 4096  # where the file system does not say


class _Interrupted(BaseException):
    """A signal arrived while a writer was open: unwind, clean up, then let it act."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


def _interrupt(signum, frame):
    raise _Interrupted(signum)


@contextlib.contextmanager
def _signals_blocked():
    """Hold SIGTERM/SIGHUP/SIGINT back for a few system calls that must not be cut apart."""
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "pthread_sigmask"):
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def shown(path) -> str:
    """A path for a one-line message: control characters escaped."""
    return "".join(c if c.isprintable() or c == " " else repr(c)[1:-1] for c in str(path))


def _limit(folder: Path, name: str, fallback: int) -> int:
    while not os.path.isdir(folder) and folder != folder.parent:
        folder = folder.parent
    try:
        return os.pathconf(folder, name)
    except (OSError, ValueError):
        return fallback


def check_output(path: str | os.PathLike) -> Path:
    """An output path the file system can take, or a one-line error naming it."""
    target = Path(path)
    text = str(target)
    if any(not (c.isprintable() or c == " ") for c in text):
        raise UsdrigError(f"{shown(text)}: output path contains a control character (newline, tab, ...)")
    folder = target.parent if str(target.parent) else Path(".")
    path_bytes, path_max = len(os.fsencode(os.path.abspath(text))), _limit(folder, "PC_PATH_MAX", PATH_MAX)
    if path_bytes >= path_max:
        raise UsdrigError(f"{text}: path is {path_bytes} bytes, longer than the system allows ({path_max - 1})")
    name_max = _limit(folder, "PC_NAME_MAX", NAME_MAX)
    for part in target.parts:
        name_bytes = len(os.fsencode(part))
        if name_bytes > name_max:
            what = "file name" if part == target.name else f"folder name {part[:16]}..."
            raise UsdrigError(f"{text}: {what} is {name_bytes} bytes, longer than the file system allows ({name_max})")
    return target


def _os_error(target, exc: OSError) -> UsdrigError:
    reason = "file name too long" if exc.errno == errno.ENAMETOOLONG else (exc.strerror or str(exc))
    return UsdrigError(f"{shown(target)}: cannot write ({reason})")


def fsync_path(path: Path) -> None:
    """Flush a file (or a folder: its entries, after renames) to disk."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_new(path: Path, data: bytes) -> None:
    """Fill an (empty, reserved) temporary file and flush it to disk."""
    fd = os.open(path, os.O_WRONLY | os.O_TRUNC | _CLOEXEC)
    try:
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view):]
        os.fsync(fd)
    finally:
        os.close(fd)


@contextlib.contextmanager
def locked(target: Path):
    """An advisory lock (flock) on a hidden file beside `target`, removed when released.

    The file is unlinked while still locked; a writer that was waiting on the removed
    file notices (its inode is no longer the one at the path) and locks afresh. Where the
    file system has no locks (ENOLCK, some network mounts) the writers do not take turns.
    """
    name = f".{target.name}.lock"
    if len(os.fsencode(name)) > NAME_MAX:
        name = f".{hashlib.sha256(os.fsencode(target.name)).hexdigest()[:16]}.lock"
    path = target.with_name(name)
    fd = _acquire(path) if fcntl is not None else None
    try:
        yield
    finally:
        if fd is not None:
            with contextlib.suppress(OSError):
                os.unlink(path)
            os.close(fd)


def _acquire(path: Path) -> int | None:
    """A descriptor holding the flock of the file now at `path` (None: no locks here)."""
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | _CLOEXEC, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
            held, now = os.fstat(fd), os.stat(path)
            if (held.st_dev, held.st_ino) == (now.st_dev, now.st_ino):
                return fd
        except FileNotFoundError:
            pass
        except OSError as exc:
            os.close(fd)
            if exc.errno not in (errno.ENOLCK, errno.EOPNOTSUPP, errno.EINVAL):
                raise
            with contextlib.suppress(OSError):
                os.unlink(path)
            return None
        except BaseException:
            os.close(fd)
            raise
        os.close(fd)


class AtomicWriter:
    """Write several files so that either all of them land or none does.

    Each add_* call writes a temporary sibling of its target at once (so a failure names
    the file it was writing); commit() renames them into place in the order they were
    added (the last one is the switch: add sublayers before the root that names them);
    abort() removes the temporaries. Use it as a context manager: it commits on success,
    aborts on any exception or signal.
    """

    def __init__(self, protected: list[str | os.PathLike] = ()):
        self._pending: list[tuple[Path, Path, str]] = []  # (temporary, real target, target as given)
        self._protected = {os.path.realpath(p) for p in protected}
        self._created: list[Path] = []  # folders this writer made, parents first
        self._hooks: list[Callable[[], None]] = []
        self._handlers: dict[int, object] = {}

    # ------------------------------------------------------------------ adding files

    def add_text(self, path: str | os.PathLike, text: str) -> None:
        self.add_bytes(path, text.encode("utf-8"))

    def add_bytes(self, path: str | os.PathLike, data: bytes) -> None:
        tmp = self.reserve(path)
        try:
            write_new(tmp, data)
        except OSError as exc:
            raise _os_error(path, exc) from None

    def after_commit(self, hook: Callable[[], None]) -> None:
        """Run `hook` after the renames, still under the lock (e.g. remove what the old root used).
        An OSError in it is ignored: the commit has happened."""
        self._hooks.append(hook)

    def reserve(self, path: str | os.PathLike) -> Path:
        """A new empty temporary beside `path`'s real target, to fill. It is created 0666 &
        ~umask (the kernel applies the umask), and Sdf.Layer.Export keeps the mode of the file
        it replaces, so every output gets that mode, also where it replaces an older file."""
        target = check_output(path)
        real = Path(os.path.realpath(target)) if target.is_symlink() else target
        if os.path.realpath(real) in self._protected:
            raise UsdrigError(f"{target}: output would overwrite an input file")
        if real.is_dir():
            raise UsdrigError(f"{target}: output path is a directory")
        folder = real.parent if str(real.parent) else Path(".")
        self._make_folder(folder, target)
        if not os.access(folder, os.W_OK):
            raise UsdrigError(f"{target}: output folder {folder} is not writable")
        stem = os.fsencode(real.stem)[:64].decode("utf-8", "ignore")
        suffix = real.suffix if len(real.suffix) <= 16 else ""
        with _signals_blocked():
            while True:
                tmp = folder / f".{stem}.{secrets.token_hex(4)}{suffix}"
                try:
                    os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | _CLOEXEC, 0o666))
                    break
                except FileExistsError:
                    continue
                except OSError as exc:
                    raise _os_error(target, exc) from None
            self._pending.append((tmp, real, str(target)))
        return tmp

    def _make_folder(self, folder: Path, target: Path) -> None:
        missing = []
        probe = folder
        while not probe.exists() and not probe.is_symlink() and probe != probe.parent:
            missing.append(probe)
            probe = probe.parent
        if not probe.is_dir():
            raise UsdrigError(f"{target}: {probe} is not a folder")
        for new in reversed(missing):
            try:
                os.mkdir(new, 0o777)
            except FileExistsError:
                continue
            except OSError as exc:
                raise _os_error(target, exc) from None
            self._created.append(new)

    # ------------------------------------------------------------------ commit, abort

    def commit(self) -> None:
        if not self._pending:
            return
        with _signals_blocked():
            switch, given = self._pending[-1][1], self._pending[-1][2]
            lock = locked(switch) if len(self._pending) > 1 or self._hooks else contextlib.nullcontext()
            try:
                with lock:
                    self._rename_all()
                    for folder in sorted({real.parent for _, real, _ in self._pending}):
                        with contextlib.suppress(OSError):
                            fsync_path(folder)  # the renames themselves reach the disk
                    for hook in self._hooks:
                        with contextlib.suppress(OSError):
                            hook()
            except OSError as exc:  # the lock file could not be made
                self._discard()
                raise _os_error(given, exc) from None
            self._pending.clear()
            self._created.clear()
            self._hooks.clear()

    def _rename_all(self) -> None:
        done: list[tuple[Path, Path | None, bool]] = []  # (target, backup, existed)
        last = len(self._pending) - 1
        try:
            for i, (tmp, real, given) in enumerate(self._pending):
                existed = os.path.lexists(real)
                backup = self._backup(real) if existed and i < last else None
                try:
                    os.replace(tmp, real)
                except OSError as exc:
                    if backup is not None:
                        with contextlib.suppress(OSError):
                            os.unlink(backup)
                    raise _os_error(given, exc) from None
                done.append((real, backup, existed))
        except UsdrigError:
            for real, backup, existed in reversed(done):  # put back what the unit replaced
                with contextlib.suppress(OSError):
                    if backup is not None:
                        os.replace(backup, real)
                    elif not existed:
                        os.unlink(real)
            self._discard()
            raise
        for _, backup, _ in done:
            if backup is not None:
                with contextlib.suppress(OSError):
                    os.unlink(backup)

    @staticmethod
    def _backup(real: Path) -> Path | None:
        """A hard link to the file a rename is about to replace (None where links fail)."""
        for _ in range(8):
            backup = real.with_name(f".{os.fsencode(real.stem)[:64].decode('utf-8', 'ignore')}."
                                    f"{secrets.token_hex(4)}.old")
            try:
                os.link(real, backup, follow_symlinks=False)
                return backup
            except FileExistsError:
                continue
            except OSError:
                return None
        return None

    def abort(self) -> None:
        with _signals_blocked():
            self._discard()

    def _discard(self) -> None:
        for tmp, _, _ in self._pending:
            with contextlib.suppress(OSError):
                tmp.unlink()
        for folder in reversed(self._created):
            with contextlib.suppress(OSError):
                folder.rmdir()
        self._pending.clear()
        self._created.clear()
        self._hooks.clear()

    # ------------------------------------------------------------------ context, signals

    def __enter__(self) -> "AtomicWriter":
        if threading.current_thread() is threading.main_thread():
            for sig in SIGNALS:
                current = signal.getsignal(sig)
                if current in (signal.SIG_DFL, signal.default_int_handler):
                    self._handlers[sig] = current
                    signal.signal(sig, _interrupt)
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        interrupted = exc if isinstance(exc, _Interrupted) else None
        try:
            try:
                if exc_type is None:
                    self.commit()
                else:
                    self.abort()
            except _Interrupted as late:  # held back during the commit, so the commit is whole
                interrupted = late
        finally:
            for sig, handler in self._handlers.items():
                signal.signal(sig, handler)
            self._handlers.clear()
        if interrupted is not None:
            signal.raise_signal(interrupted.signum)  # now the signal's own action: exit, KeyboardInterrupt
            raise interrupted  # a handler that returned: still leave the with-block
