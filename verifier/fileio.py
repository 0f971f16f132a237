"""Writing files so that nothing is lost: atomic replacement, whole-block appends, outputs vs inputs.

Idea
----
Every file the tool writes (reports, ``--json-out``, certificates, model
copies, ``synth -o``, ``draw -o``, plots) goes through
:func:`write_bytes_atomic`: the bytes are written to a temporary file in the
*same folder* (``.NAME.XXXXXXXX.verifier-tmp``), flushed and ``fsync``-ed,
then moved over the destination with :func:`os.replace`, which POSIX makes
atomic within one file system; the folder is ``fsync``-ed last so the rename
itself survives a crash.  A reader, a crash, ``SIGKILL`` or Ctrl-C therefore
sees the old file or the new one, never a truncated mix.  On any exception
(``KeyboardInterrupt`` and the CLI's SIGTERM exception included: the handler
catches :class:`BaseException`) the temporary file is removed; only
``SIGKILL`` or a power cut can leave one behind, which
:func:`remove_stale_temporaries` clears (``certify --write`` calls it under
its lock).

The new file gets the destination's permission bits when it exists, else
``0o666`` less the umask (what ``open(path, "w")`` gives), not the ``0o600``
of :func:`tempfile.mkstemp`.  A destination that is a symbolic link is
written through (the link stays, its target is replaced).  A destination that
exists and is not a regular file (``/dev/null``, ``/dev/stdout``, a FIFO) is
written in place: it cannot be replaced, and need not be.

:func:`append_text` serves files that other steps append to
(``$GITHUB_STEP_SUMMARY``): the whole block is one ``write`` on a descriptor
opened with ``O_APPEND`` (so concurrent appenders do not interleave inside a
block on a local file system), then ``fsync``; if the write fails part-way
(a full disk) the file is truncated back to its old size.

:func:`refuse_inputs` is the guard of every command with an output option:
an output path that resolves to one of the run's inputs (same path after
symbolic links, or the same file through a hard link) is refused before
anything runs, with an :class:`OutputError` (exit 2).

Limitations
-----------
Atomicity is per file.  A set of files that must change together (the
baseline of ``verifier certify --write``) needs more:
:func:`verifier.checks.certify.write_baseline` writes new copies under new,
content-addressed names and switches the certificate last.  On file systems
without atomic rename (some network mounts) the guarantees are those of the
file system.
"""

from __future__ import annotations

import errno
import os
import signal
import stat
import threading
from collections.abc import Iterable, Mapping
from contextlib import contextmanager
from pathlib import Path

from .errors import VerifierError

__all__ = [
    "OutputError",
    "TEMP_SUFFIX",
    "write_bytes_atomic",
    "open_atomic",
    "write_text_atomic",
    "copy_file_atomic",
    "append_text",
    "remove_stale_temporaries",
    "refuse_inputs",
    "same_file",
    "signals_deferred",
]

#: Suffix of the temporary files (``.NAME.<16 hex>.verifier-tmp``), so stale ones can be recognised.
TEMP_SUFFIX = ".verifier-tmp"


class OutputError(VerifierError):
    """An output file cannot be written (missing folder, a directory, no permission, full disk),
    or an output would overwrite an input of the run."""


def _describe(exc: OSError, folder: Path | None = None) -> str:
    if exc.errno == errno.ENOENT and folder is not None and folder.is_dir():
        return f"cannot create a file in {folder}"
    if exc.errno == errno.ENOSPC:
        return "no space left on the device"
    if exc.errno == errno.EDQUOT:
        return "disk quota exceeded"
    if exc.errno == errno.ENOENT:
        return "its folder does not exist"
    if exc.errno == errno.EISDIR:
        return "is a directory"
    if exc.errno in (errno.EACCES, errno.EPERM):
        return "permission denied"
    if exc.errno == errno.EROFS:
        return "read-only file system"
    return exc.strerror or str(exc)


def _target(path: str | Path) -> Path:
    """The file to replace: ``path`` with symbolic links resolved (so a link is written through)."""
    p = Path(path)
    if p.is_symlink():
        return Path(os.path.realpath(p))
    return p


def _fsync_dir(directory: Path) -> None:
    try:
        fd = os.open(directory, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        n = os.write(fd, view)
        view = view[n:]


def write_bytes_atomic(path: str | Path, data: bytes, *, make_parents: bool = False) -> Path:
    """Replace ``path`` by ``data`` atomically (temporary file in the same folder, fsync, rename).

    Parameters
    ----------
    path : path
        The destination.
    data : bytes
    make_parents : bool
        Create missing parent folders (otherwise a missing folder is an error).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    OutputError
        The file cannot be written; the message names it and says why.
    """
    with open_atomic(path, make_parents=make_parents) as fh:
        fh.write(data)
    return Path(path)


@contextmanager
def open_atomic(path: str | Path, *, make_parents: bool = False, buffering: int = 1 << 20):
    """A binary file to write ``path`` through, replaced atomically when the block ends without error.

    The streaming form of :func:`write_bytes_atomic` (same temporary file,
    permissions, ``fsync`` and rename): a writer that produces a large file
    piece by piece (the streaming ``.wmod`` writer) never holds it in memory.
    On any exception, Ctrl-C included, the temporary file is removed and the
    destination is left as it was.

    Raises
    ------
    OutputError
        The file cannot be written; the message names it and says why.

    Examples
    --------
    >>> import tempfile, os
    >>> d = tempfile.mkdtemp()
    >>> with open_atomic(os.path.join(d, "out.txt")) as fh:
    ...     _ = fh.write(b"line 1")
    >>> open(os.path.join(d, "out.txt"), "rb").read()
    b'line 1'
    """
    path = Path(path)
    target = _target(path)
    try:
        st = os.stat(target)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise OutputError(f"{path}: cannot write: {_describe(exc)}") from None
    if st is not None and stat.S_ISDIR(st.st_mode):
        raise OutputError(f"{path}: cannot write: is a directory")
    if st is not None and not stat.S_ISREG(st.st_mode):  # a device or a FIFO: write in place
        try:
            fh = open(target, "wb")
        except OSError as exc:
            raise OutputError(f"{path}: cannot write: {_describe(exc)}") from None
        try:
            with fh:
                yield fh
        except OSError as exc:
            raise OutputError(f"{path}: cannot write: {_describe(exc)}") from None
        return
    folder = target.parent
    if make_parents:
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"{path}: cannot create its folder {folder}: {_describe(exc)}") from None
    elif not folder.is_dir():
        raise OutputError(f"{path}: cannot write: its folder {folder} does not exist" if not folder.exists()
                          else f"{path}: cannot write: {folder} is not a directory")
    tmp = folder / f".{target.name}.{os.urandom(8).hex()}{TEMP_SUFFIX}"  # secrets.token_hex(8) without hashlib
    fh = None
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0), 0o666)
        try:
            if st is not None:
                os.fchmod(fd, stat.S_IMODE(st.st_mode))
            fh = os.fdopen(fd, "wb", buffering=buffering)
        except BaseException:
            os.close(fd)
            raise
        yield fh
        fh.flush()
        os.fsync(fh.fileno())
        fh.close()
        fh = None
        os.replace(tmp, target)
    except BaseException as exc:
        if fh is not None:
            try:
                fh.close()
            except OSError:
                pass
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(exc, OSError):
            raise OutputError(f"{path}: cannot write: {_describe(exc, folder)}") from None
        raise
    _fsync_dir(folder)


def write_text_atomic(path: str | Path, text: str, *, encoding: str = "utf-8", make_parents: bool = False) -> Path:
    """:func:`write_bytes_atomic` of ``text`` encoded (UTF-8 by default)."""
    return write_bytes_atomic(path, text.encode(encoding), make_parents=make_parents)


def copy_file_atomic(src: str | Path, dst: str | Path, *, make_parents: bool = False) -> bytes:
    """Copy ``src`` to ``dst`` atomically; returns the bytes copied (so the caller can hash what it wrote).

    Raises
    ------
    OutputError
        ``src`` cannot be read, or ``dst`` cannot be written.
    """
    try:
        data = Path(src).read_bytes()
    except OSError as exc:
        raise OutputError(f"{src}: cannot read it to copy it to {dst}: {_describe(exc)}") from None
    write_bytes_atomic(dst, data, make_parents=make_parents)
    return data


def append_text(path: str | Path, text: str, *, encoding: str = "utf-8", make_parents: bool = False) -> Path:
    """Append ``text`` to ``path`` as one block (one ``write`` with ``O_APPEND``, then fsync).

    The file is created if missing.  If the write fails part-way (a full
    disk), the file is truncated back to its previous size, so a reader
    never sees half a block.

    Raises
    ------
    OutputError
    """
    path = Path(path)
    data = text.encode(encoding)
    if make_parents:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"{path}: cannot create its folder: {_describe(exc)}") from None
    try:
        fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o666)
    except OSError as exc:
        raise OutputError(f"{path}: cannot append: {_describe(exc)}") from None
    try:
        st = os.fstat(fd)
        size = st.st_size
        try:
            n = os.write(fd, data)
            if n < len(data):  # a regular file takes the whole block or fails; anything else: write the rest
                _write_all(fd, data[n:])
            if stat.S_ISREG(st.st_mode):
                os.fsync(fd)
        except BaseException as exc:
            if stat.S_ISREG(st.st_mode):
                try:
                    os.ftruncate(fd, size)
                except OSError:
                    pass
            if isinstance(exc, OSError):
                raise OutputError(f"{path}: cannot append: {_describe(exc)}") from None
            raise
    finally:
        os.close(fd)
    return path


#: The signals :func:`signals_deferred` holds back (Ctrl-C, kill, a closed terminal).
DEFERRED_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


@contextmanager
def signals_deferred():
    """Hold back SIGINT, SIGTERM and SIGHUP for the duration of a short critical section.

    A signal that arrives meanwhile is held and delivered (its handler runs,
    ``KeyboardInterrupt`` is raised, or its default action is taken) when the
    block ends, so a sequence of steps that must not be cut between two of
    them (switching a baseline and removing what the old one used)
    completes.  Only in the main thread (elsewhere a no-op: Python runs
    handlers in the main thread).  ``SIGKILL`` cannot be held back; the
    callers stay correct without it.

    Two mechanisms, because one is not enough: the signals are blocked in
    this thread (``pthread_sigmask``), and their Python handlers are replaced
    for the block by one that only records them.  Blocking alone fails as soon
    as the process has another thread (a worker pool, a progress timer): the
    kernel then delivers a process-directed signal to that thread, and Python
    runs the handler in the main thread at once, inside the block.  A recorded
    signal is raised again after the handlers are restored; one still pending
    in the kernel reaches the restored handler when the mask is lifted.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: list[int] = []

    def hold(signum, frame):
        held.append(signum)

    previous = {}
    for signum in DEFERRED_SIGNALS:
        try:
            previous[signum] = signal.signal(signum, hold)
        except (ValueError, OSError, TypeError):
            pass
    old = signal.pthread_sigmask(signal.SIG_BLOCK, DEFERRED_SIGNALS) if hasattr(signal, "pthread_sigmask") else None
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler if handler is not None else signal.SIG_DFL)
        if old is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)  # what the kernel still holds goes to the restored handlers
        for signum in dict.fromkeys(held):
            signal.raise_signal(signum)


def remove_stale_temporaries(folder: str | Path) -> list[Path]:
    """Remove the temporary files that a killed writer left in ``folder`` (not recursive).

    Only names of the form ``.NAME.<16 hex>.verifier-tmp`` are touched.  Call
    it only where no other writer can be at work (under a lock).
    """
    removed = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for e in entries:
        name = e.name
        if not (name.startswith(".") and name.endswith(TEMP_SUFFIX)):
            continue
        token = name[: -len(TEMP_SUFFIX)].rsplit(".", 1)[-1]
        if len(token) != 16 or any(c not in "0123456789abcdef" for c in token):
            continue
        try:
            if e.is_file(follow_symlinks=False):
                os.unlink(e.path)
                removed.append(Path(e.path))
        except OSError:
            pass
    return removed


def same_file(a: str | Path, b: str | Path) -> bool:
    """Whether ``a`` and ``b`` name the same file (same path after resolving links, or the same inode)."""
    try:
        if os.path.realpath(a) == os.path.realpath(b):
            return True
        return os.path.samefile(a, b)
    except (OSError, ValueError):
        return False


def refuse_inputs(outputs: Mapping[str, str | Path | None], inputs: Iterable[tuple[str, str | Path]],
                  *, makes_folders: Iterable[str] = ()) -> None:
    """Refuse to run when an output would overwrite an input, or two outputs are one file.

    Also checks what can be checked before a long run: an output that is a
    directory, or whose folder does not exist (unless its option is in
    ``makes_folders``: those writers create it).

    Parameters
    ----------
    outputs : mapping
        Option name (``--json-out``, ``-o``, ...) -> path (None and ``-``: no file).
    inputs : iterable of (role, path)
        The run's input files (property file, models, policy, mission, scenario, baseline, ...).
    makes_folders : iterable of str
        Options whose writer creates missing folders.

    Raises
    ------
    OutputError
        Naming the option, the path and the input it would overwrite.
    """
    ins = [(role, Path(p)) for role, p in inputs if p is not None]
    makes = set(makes_folders)
    seen: list[tuple[str, Path]] = []
    for opt, out in outputs.items():
        if out is None or str(out) == "-":
            continue
        out = Path(out)
        if out.is_dir():
            raise OutputError(f"{opt} {out}: cannot write: is a directory")
        folder = _target(out).parent
        if opt not in makes and not folder.is_dir():
            raise OutputError(f"{opt} {out}: cannot write: its folder {folder} does not exist" if not folder.exists()
                              else f"{opt} {out}: cannot write: {folder} is not a directory")
        for role, p in ins:
            if same_file(out, p):
                raise OutputError(f"{opt} {out}: is an input of this run ({role} {p}); refusing to overwrite it")
        for other, q in seen:
            if same_file(out, q):
                raise OutputError(f"{opt} {out}: {other} writes the same file")
        seen.append((opt, out))
