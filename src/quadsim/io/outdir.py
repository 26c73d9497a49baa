"""Output folders and files as transactions: staged, locked, committed in one step.

Every command that writes (``quadsim fly``, ``compare``, ``report``, ``view --export``,
``linearize/trim/equations -o``, and :func:`quadsim.write_results` given a folder) goes through
this module:

* :func:`staged_output` (a folder): the caller writes into a fresh staging folder beside the
  target (``.NAME.stage-XXXXXXXX``, same file system); on success the staging folder replaces the
  target in one step (``renameat2(RENAME_EXCHANGE)`` where the kernel has it, otherwise rename the
  old folder aside, rename the new one in, delete the old); on any exception (a write error,
  Ctrl-C) the staging folder is deleted and the previous folder is left as it was.
* :func:`staged_file` / :func:`write_file` (one file): the same with a temporary file
  ``.NAME.XXXXXXXX.tmp`` and :func:`os.replace`.

A lock (:func:`fcntl.flock` on ``.NAME.lock`` beside the target, removed when released) admits one
writer per target: a second one is **refused** at once with :class:`OutputError` (exit 2 on the
command line), never queued, so a script never waits on a stuck run. Holding the lock, a writer
first repairs what killed writers left (a target renamed aside and not back is restored, stale
staging folders and temporary files are deleted), so nothing of a killed run survives the next
run on the same target.

A folder is replaced only if every entry in it is a file the command writes (``owns`` patterns,
e.g. :data:`RUN_FOLDER`), so pointing ``-o`` at a folder holding other files (a home folder, a
project) is refused instead of deleting them. Files and folders are created with the user's
umask (``0o666`` / ``0o777`` masked). Missing parent folders are created (and removed again if
nothing is committed); a parent that is a file or cannot be created is an :class:`OutputError`.

:func:`safe_name` turns a scenario or sweep ``name`` into one file-name component for the default
``out/NAME``, so a name can never lead a write outside ``out/``.
"""

from __future__ import annotations

import contextlib
import errno
import fnmatch
import os
import re
import secrets
import shutil
import signal
import sys
import unicodedata
from collections.abc import Iterable, Iterator
from pathlib import Path

#: What a run folder of ``quadsim fly`` / :func:`quadsim.write_results` may hold (``a/b``: inside ``a/``).
RUN_FOLDER = ("trajectory.csv", "trajectory.parquet", "summary.json", "sensors.csv", "sensors_*.csv",
              "report.html", "figures/*.png", "figures/*.pdf", "figures/*.svg")
#: The root of the default output folders (``out/NAME``).
OUT_ROOT = Path("out")
#: Longest name :func:`safe_name` returns [characters].
NAME_MAX = 64
_WINDOWS_RESERVED = {"CON", "PRN", "AUX", "NUL", *(f"COM{i}" for i in range(1, 10)),
                     *(f"LPT{i}" for i in range(1, 10))}
_HEX = "[0-9a-f]{8}"
#: Litter of file browsers, never a user's data: a folder holding them may still be replaced.
_LITTER = (".DS_Store", "Thumbs.db", "desktop.ini")


class OutputError(ValueError):
    """An output target that cannot be written: ``str(exc)`` is ``"<key>: <reason>"`` (one line)."""

    def __init__(self, key: str, reason: str) -> None:
        from quadsim.io.errors import one_line

        self.key, self.reason = key, one_line(reason)
        super().__init__(f"{key}: {self.reason}")


def safe_name(name: object, fallback: str = "run") -> str:
    """``name`` as one safe file-name component (the default output folder ``out/NAME``).

    Unicode is NFC-normalised; every run of characters other than letters, digits, ``.``, ``_``
    and ``-`` (path separators, spaces, control characters, ...) becomes ``_``, and a run of
    punctuation around such a ``_`` shrinks to it (``a/../b`` is ``a_b``); leading and
    trailing ``.``, ``_`` and ``-`` are dropped (no hidden files, no ``..``, nothing that reads as
    an option); the result is cut to :data:`NAME_MAX` characters; a Windows device name (``CON``,
    ``NUL``, ...) gets a trailing ``_``. An empty result is ``fallback`` (sanitised the same way).

    >>> safe_name("../x"), safe_name("/etc/passwd"), safe_name("my run 1")
    ('x', 'etc_passwd', 'my_run_1')
    """
    text = unicodedata.normalize("NFC", str(name if name is not None else ""))
    text = re.sub(r"[^\w.\-]+", "_", text)
    text = re.sub(r"[._-]*_[._-]*", "_", text)  # "a/../b" -> "a_b", not "a_.._b"
    text = text.strip("._-")[:NAME_MAX].rstrip("._-")
    if text.split(".")[0].upper() in _WINDOWS_RESERVED:
        text += "_"
    if not text:
        return safe_name(fallback) if fallback and fallback != name else "run"
    return text


def default_folder(name: object, fallback: str, prefix: str = "") -> Path:
    """``out/PREFIX+safe_name(name or fallback)``: where a command writes when no ``-o`` is given."""
    return OUT_ROOT / safe_name(prefix + safe_name(name or fallback, fallback=safe_name(fallback)))


# ------------------------------------------------------------------------------------------------
# checks


def _absolute(target, key: str) -> Path:
    text = os.fspath(target)
    if not str(text).strip():
        raise OutputError(key, "empty path")
    path = Path(os.path.realpath(os.path.abspath(text)))
    if path.name in ("", ".", ".."):
        raise OutputError(key, f"{text}: give a folder or file name, not the root or '..'")
    with contextlib.suppress(OSError):
        if Path.cwd().resolve().is_relative_to(path):
            raise OutputError(key, f"{text} is the current folder or holds it; give a folder inside it")
    return path


def _missing_parents(path: Path, shown: str, key: str) -> list[Path]:
    """Ancestors of ``path`` that do not exist yet (outermost first); raises if one is a file."""
    missing = []
    parent = path.parent
    while not parent.exists():
        if parent.is_symlink():
            raise OutputError(key, f"{shown}: {parent} is a broken link")
        missing.append(parent)
        parent = parent.parent
    if not parent.is_dir():
        raise OutputError(key, f"{shown}: {parent} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(key, f"{shown}: cannot write into {parent} (permission denied)")
    return missing[::-1]


def check_folder(target, key: str = "-o") -> Path:
    """Raise :class:`OutputError` unless ``target`` is a folder that can be written (existing, or
    creatable with its missing parents); writes nothing. Returns the absolute path."""
    path = _absolute(target, key)
    if path.exists() and not path.is_dir():
        raise OutputError(key, f"{target} exists and is not a folder")
    if path.is_dir() and not os.access(path, os.W_OK | os.X_OK):
        raise OutputError(key, f"{target}: cannot write into it (permission denied)")
    _missing_parents(path, str(target), key)
    return path


def check_file(target, key: str = "-o") -> Path:
    """Raise :class:`OutputError` unless ``target`` names a file that can be written; writes nothing."""
    path = _absolute(target, key)
    if path.is_dir():
        raise OutputError(key, f"{target} is a folder; give a file name")
    if path.exists() and not path.is_file():
        raise OutputError(key, f"{target} is not a regular file")
    _missing_parents(path, str(target), key)
    return path


def _make_parents(path: Path, shown: str, key: str) -> list[Path]:
    created = []
    try:
        for folder in _missing_parents(path, shown, key):
            folder.mkdir()
            created.append(folder)
    except OSError as exc:
        _remove_parents(created)
        where = exc.filename or path.parent
        raise OutputError(key, f"{shown}: cannot create {where} ({exc.strerror or exc})") from None
    return created


def _remove_parents(created: list[Path]) -> None:
    for folder in reversed(created):
        with contextlib.suppress(OSError):
            folder.rmdir()


def _owned(folder: Path, patterns: Iterable[str]) -> list[str]:
    """Entries of ``folder`` that no pattern of ``patterns`` describes (``a/*.png``: inside ``a/``)."""
    top = [p for p in patterns if "/" not in p] + list(_LITTER)
    sub: dict[str, list[str]] = {}
    for p in patterns:
        if "/" in p:
            d, _, rest = p.partition("/")
            sub.setdefault(d, list(_LITTER)).append(rest)

    def ours(name: str, pats: list[str]) -> bool:
        if any(fnmatch.fnmatchcase(name, p) for p in pats):
            return True
        # a hidden temporary file of an earlier, killed writer: ".trajectory.csv.XXXX", ".position.tmp.png"
        return name.startswith(".") and any(fnmatch.fnmatchcase(name[1:], p + "*") or
                                            fnmatch.fnmatchcase(name[1:].replace(".tmp", ""), p) for p in pats)

    foreign = []
    for entry in sorted(os.listdir(folder)):
        full = folder / entry
        if full.is_dir() and not full.is_symlink() and entry in sub:
            foreign += [f"{entry}/{e}" for e in sorted(os.listdir(full))
                        if not ((full / e).is_file() and ours(e, sub[entry]))]
        elif not ((full.is_file() or full.is_symlink()) and ours(entry, top)):
            foreign.append(entry + ("/" if full.is_dir() else ""))
    return foreign


# ------------------------------------------------------------------------------------------------
# the lock


def lock_file(lock_path: Path, mode: int = 0o666) -> int | None:
    """Take an exclusive ``flock`` on ``lock_path`` (created if missing) without waiting.

    Returns the open descriptor, or None when another process holds the lock. If the holder
    removed the file after we opened it, the new file is locked instead (the inode is checked).
    ``OSError`` from creating the file propagates.
    """
    import fcntl

    while True:
        fd = os.open(lock_path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, mode)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            return None
        try:
            same = os.stat(lock_path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            return fd
        os.close(fd)


@contextlib.contextmanager
def output_lock(target, key: str = "-o") -> Iterator[Path]:
    """Hold the writer's lock of ``target`` (a folder or a file): ``.NAME.lock`` beside it.

    Refuses at once (:class:`OutputError`) if another process holds it. The lock file is removed
    when released; yields the absolute target. Also repairs what killed writers left beside it
    (see the module docstring).
    """
    path = _absolute(target, key)
    lock_path = path.parent / f".{path.name}.lock"
    try:
        fd = lock_file(lock_path)
    except OSError as exc:
        raise OutputError(key, f"{target}: cannot create the lock file {lock_path} "
                               f"({exc.strerror or exc})") from None
    if fd is None:
        raise OutputError(key, f"{target} is being written by another quadsim process; wait for it "
                               "or choose another output")
    try:
        _repair(path)
        yield path
    finally:
        with contextlib.suppress(OSError):
            os.unlink(lock_path)
        os.close(fd)


def _repair(path: Path) -> None:
    """Holding the lock of ``path``: restore a target renamed aside by a killed commit, then delete
    staging folders, set-aside folders and temporary files of killed writers."""
    parent, name = path.parent, re.escape(path.name)
    stale = re.compile(rf"^\.{name}\.(?:stage-{_HEX}|old-{_HEX}|{_HEX}\.tmp)$")
    olds = sorted((parent / e for e in os.listdir(parent) if re.match(rf"^\.{name}\.old-{_HEX}$", e)),
                  key=lambda p: p.stat().st_mtime)
    if olds and not os.path.lexists(path):
        os.rename(olds[-1], path)
    for entry in os.listdir(parent):
        if stale.match(entry):
            _delete(parent / entry)


def _delete(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
        if path.exists():  # a straggler wrote into it while it went: once more
            shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(FileNotFoundError):
            path.unlink()


# ------------------------------------------------------------------------------------------------
# committing


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """Defer SIGINT and SIGTERM over a commit (a few renames): one that arrives meanwhile is
    dropped, the run being complete. Python runs signal handlers in the main thread only, so the
    handlers are swapped (in the main thread; elsewhere a commit runs as it is)."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.signal(s, lambda signum, frame: None) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in old.items():
            if handler is not None:
                signal.signal(s, handler)


def _exchange(a: Path, b: Path) -> bool:
    """Swap ``a`` and ``b`` atomically (Linux ``renameat2(RENAME_EXCHANGE)``); False where unsupported."""
    if not sys.platform.startswith("linux"):
        return False
    import ctypes

    try:
        renameat2 = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    if renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP, errno.EPERM):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _commit_folder(stage: Path, path: Path) -> None:
    if not os.path.lexists(path):
        os.rename(stage, path)
        return
    if _exchange(stage, path):  # the stage now holds the previous result
        _delete(stage)
        return
    old = path.parent / f".{path.name}.old-{secrets.token_hex(4)}"
    os.rename(path, old)
    try:
        os.rename(stage, path)
    except BaseException:
        os.rename(old, path)
        raise
    _delete(old)


def staged_output(target, key: str = "-o", owns: Iterable[str] = RUN_FOLDER):
    """Write a folder as one transaction: yields an empty staging folder; on a normal exit it
    replaces ``target`` in one step, on an exception it is deleted and ``target`` is untouched.

    Parameters
    ----------
    target : str or Path
        The result folder. It may exist if every entry in it matches ``owns`` (what the command
        writes); missing parent folders are created.
    key : str
        The option named in error messages (``-o``, ``--plots``).
    owns : iterable of str
        ``fnmatch`` patterns of the entries the command writes (``figures/*.png``: inside
        ``figures/``); default :data:`RUN_FOLDER`.

    Raises
    ------
    OutputError
        ``target`` is a file, holds other files, is being written by another process, or its
        folder cannot be created or written (nothing is written).
    """
    def refuse_foreign(path: Path, shown: str) -> None:
        foreign = _owned(path, tuple(owns)) if path.is_dir() else []
        if foreign:
            listed = ", ".join(foreign[:3]) + (f" and {len(foreign) - 3} more" if len(foreign) > 3 else "")
            raise OutputError(key, f"{shown} holds files this command does not write ({listed}); "
                                   "it would replace them: choose a new or empty folder")

    return _transaction(target, key, check_folder, True, refuse_foreign, _make_stage, _commit_folder)


def _make_stage(path: Path) -> Path:
    stage = path.parent / f".{path.name}.stage-{secrets.token_hex(4)}"
    stage.mkdir(0o777)  # the umask applies
    return stage


@contextlib.contextmanager
def _transaction(target, key: str, check, lock, before, make, commit) -> Iterator[Path]:
    """The one transaction of :func:`staged_output` and :func:`staged_file`: ``check`` the target,
    create missing parents, take the lock (``lock``: True the target's, a path that one's, False
    none), ``before(path, shown)`` under the lock, ``make(path)`` a fresh staging entry (raises
    FileExistsError on a name clash), yield it, ``commit(new, path)`` with SIGINT/SIGTERM held;
    on an exception delete the staging entry and the parents created."""
    path = _absolute(target, key)
    shown = str(target)
    check(target, key)
    created = _make_parents(path, shown, key)
    try:
        with output_lock(path if lock is True else lock, key) if lock else contextlib.nullcontext():
            if lock and lock is not True:  # under another target's lock: repair this one's leftovers too
                _repair(path)
            before(path, shown)
            new = _fresh(path, shown, key, make)
            try:
                yield new
                with _signals_held():
                    commit(new, path)
            except BaseException:
                _delete(new)
                raise
    except BaseException:
        if not path.exists():
            _remove_parents(created)
        raise


def _fresh(path: Path, shown: str, key: str, make) -> Path:
    for _ in range(100):
        try:
            return make(path)
        except FileExistsError:
            continue
        except OSError as exc:
            raise OutputError(key, f"{shown}: cannot write into {path.parent} ({exc.strerror or exc})") from None
    raise OutputError(key, f"{shown}: no free staging name")


def staged_file(target, key: str = "-o", lock: bool | str | Path = True):
    """Write one file as a transaction: yields a new empty temporary file beside ``target``
    (``.NAME.XXXXXXXX.tmp``, created with the user's umask) to write; on a normal exit it
    replaces ``target`` (:func:`os.replace`), on an exception it is deleted.

    ``lock``: True locks ``target`` itself; a path locks that (e.g. the run folder the file goes
    into); False takes no lock (inside a staging folder, which is private). Missing parent
    folders are created.

    Raises
    ------
    OutputError
        ``target`` is a folder, is locked by another writer, or cannot be written.
    """
    return _transaction(target, key, check_file, lock, lambda path, shown: None, _make_temp, os.replace)


def _make_temp(path: Path) -> Path:
    tmp = path.parent / f".{path.name}.{secrets.token_hex(4)}.tmp"
    os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, 0o666))  # the umask applies
    return tmp


def write_file(target, data: str | bytes, key: str = "-o", lock: bool | str | Path = True) -> Path:
    """Write ``data`` (text as UTF-8) to ``target`` through :func:`staged_file`; returns ``target``."""
    with staged_file(target, key, lock) as tmp:
        tmp.write_bytes(data.encode("utf-8") if isinstance(data, str) else data)
    return Path(target)


__all__ = ["OUT_ROOT", "RUN_FOLDER", "NAME_MAX", "OutputError", "check_file", "check_folder", "default_folder",
           "output_lock", "safe_name", "staged_file", "staged_output", "write_file"]
