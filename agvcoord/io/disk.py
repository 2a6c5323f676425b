"""The file layer: reading files and standard input, writing files atomically.

The one module that opens files: :func:`read_document` reads a YAML or JSON file (the parsing
is :mod:`agvcoord.io.text`'s), :func:`write_atomic` and :func:`open_output` write every output
of the package (results, caches, roadmaps, traces, pictures, studies) so that no reader ever
sees half a file, and :func:`check_outputs` refuses an output that would overwrite an input.
"""

from __future__ import annotations

import contextlib
import errno
import importlib
import os
import re
import stat
import sys
import tempfile
import time
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import IO, Any

from agvcoord.errors import AgvcoordError, InputError, Problem
from agvcoord.io.text import parse_text
from agvcoord.model.document import Document

#: Files larger than this are refused before parsing [bytes].
MAX_DOCUMENT_BYTES = 64 * 1024 * 1024


def read_bytes(path: Path) -> bytes:
    """A file's bytes, refused with an :class:`InputError` when missing, a folder, or too big."""
    source = str(path)
    try:
        if path.is_dir():
            raise InputError([Problem(source, "", "is a directory, not a file")])
        size = path.stat().st_size
        if size > MAX_DOCUMENT_BYTES:
            raise InputError(
                [
                    Problem(
                        source, "", f"the file is {size} bytes; the limit is {MAX_DOCUMENT_BYTES}"
                    )
                ]
            )
        return path.read_bytes()
    except FileNotFoundError as exc:
        raise InputError([Problem(source, "", "no such file")]) from exc
    except OSError as exc:
        raise InputError([Problem(source, "", f"cannot read the file: {exc.strerror}")]) from exc


def read_document(path: str | Path) -> Document:
    """Read a YAML or JSON file; ``-`` reads standard input. Raises :class:`InputError`."""
    if str(path) == "-":
        return parse_text(sys.stdin.read(), "<stdin>")
    p = Path(path)
    source = str(path)
    raw = read_bytes(p)
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(
            [
                Problem(
                    source, f"byte {exc.start}", "not UTF-8 text; expected a YAML or JSON document"
                )
            ]
        ) from exc
    if "\x00" in text:
        raise InputError(
            [Problem(source, "", "binary data (NUL bytes); expected a YAML or JSON document")]
        )
    suffix = p.suffix.lower()
    fmt = "json" if suffix == ".json" else "yaml" if suffix in (".yaml", ".yml") else None
    return parse_text(text, source, fmt)


def check_outputs(
    outputs: Mapping[str, str | Path | None], inputs: Mapping[str, str | Path | None] | None = None
) -> None:
    """Refuse, before anything is written, an output that is an input or another output.

    ``outputs`` and ``inputs`` map what to call each file in the message (``"result
    (--output)"``, ``"roadmap"``) to its path; None is skipped. Two paths are the same file
    when they name one inode (through symlinks, ``./x`` or ``x``, hard links), or, for a file
    that does not exist yet, when they resolve to one path. ``-`` is stdin among the inputs and
    stdout among the outputs, as are ``/dev/stdin`` and ``/dev/stdout``. Devices and FIFOs
    (``/dev/null``) are not files to protect: any number of outputs may go there.

    Raises
    ------
    agvcoord.errors.AgvcoordError
        Naming the output and the file it would destroy.
    """
    read: list[tuple[tuple[Any, ...], str, str]] = []
    for label, path in (inputs or {}).items():
        key = None if path is None else _file_identity(path, reading=True)
        if key is not None and key[0] != "missing":
            read.append((key, label, str(path)))
    written: list[tuple[tuple[Any, ...], str, str]] = []
    for label, path in outputs.items():
        key = None if path is None else _file_identity(path, reading=False)
        if key is None:
            continue
        for other, other_label, other_path in read:
            if key == other:
                raise AgvcoordError(
                    f"{path}: the {label} is the same file as the {other_label} "
                    f"{other_path!r}, which this command reads; write it to another path"
                )
        for other, other_label, other_path in written:
            if key == other and key[0] == "descriptor":
                stream = {1: "standard output", 2: "standard error"}.get(key[1])
                raise AgvcoordError(
                    f"{path}: the {label} and the {other_label} would both go to "
                    f"{stream or f'file descriptor {key[1]}'}; give each its own path"
                )
            if key == other:
                raise AgvcoordError(
                    f"{path}: the {label} is the same file as the {other_label} "
                    f"{other_path!r}; give each its own path"
                )
        written.append((key, label, str(path)))


def _file_identity(path: str | Path, reading: bool) -> tuple[Any, ...] | None:
    """What makes two paths the same file; None for what is not a file to protect."""
    name = str(path)
    fd = (0 if reading else 1) if name == "-" else _descriptor(name)
    if fd is not None:
        return ("descriptor", fd)
    try:
        st = os.stat(name)
    except FileNotFoundError:
        return ("missing", os.path.realpath(name))
    except OSError:
        return None  # unreadable or a loop: reading or writing it will say so
    if stat.S_ISREG(st.st_mode):
        return ("file", st.st_dev, st.st_ino)
    return None


def make_directory(path: str | Path) -> None:
    """Create the folder ``path`` (and its parents) for outputs; an existing folder is fine.

    Raises
    ------
    agvcoord.errors.AgvcoordError
        When it cannot be made (a file in the way, no permission); it says which and why.
    """
    try:
        Path(path).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise AgvcoordError(
            f"{path}: cannot make the folder: {exc.strerror or exc}"
            + (" (a file of that name is in the way)" if isinstance(exc, FileExistsError) else "")
        ) from exc


def write_atomic(path: str | Path, text: str | bytes) -> None:
    """Write ``text`` (or bytes) to ``path`` so that no reader ever sees half a file.

    A regular file (or a new one) is written as a temporary file beside it and renamed into
    place, so concurrent writers leave one whole file and a failed write leaves the old one. A
    symlink is followed: the file it names is replaced that way and the link stays. Special
    files, which a rename would replace, are written directly: ``-`` and ``/dev/stdout`` (or
    ``/dev/stderr``, ``/dev/fd/N``) are that stream of this process; a character device such
    as ``/dev/null``, a FIFO or a socket is opened and written. Temporaries of earlier writers
    of the same file that were killed are removed (see :func:`open_output`).

    Raises
    ------
    agvcoord.errors.AgvcoordError
        When the file cannot be written; it says which file and why.
    """
    with open_output(path, binary=isinstance(text, bytes)) as handle:
        handle.write(text)


#: A temporary nobody holds that has not changed for this long is stale, whatever its pid [s].
STALE_TEMPORARY_SECONDS = 600.0

_fcntl: Any = importlib.import_module("fcntl") if os.name == "posix" else None
_DESCRIPTOR_NAMES = {"/dev/stdin": 0, "/dev/stdout": 1, "/dev/stderr": 2}
_DESCRIPTOR_PATH = re.compile(r"/(?:dev/fd|proc/(?:self|thread-self|\d+)/fd)/(\d+)")


def _descriptor(path: str) -> int | None:
    """The file descriptor a name like ``/dev/stdout`` or ``/dev/fd/3`` means, if it is one."""
    name = os.path.normpath(os.path.abspath(path))
    if name in _DESCRIPTOR_NAMES:
        return _DESCRIPTOR_NAMES[name]
    found = _DESCRIPTOR_PATH.fullmatch(name)
    if found is None:
        return None
    owner = name.split("/")[2]
    if name.startswith("/proc/") and owner.isdigit() and int(owner) != os.getpid():
        return None  # another process's descriptor: an ordinary path to follow
    return int(found.group(1))


@contextlib.contextmanager
def open_output(path: str | Path, binary: bool = False) -> Iterator[IO[Any]]:
    """A handle to write ``path`` piece by piece, with the guarantees of :func:`write_atomic`.

    For a regular file the content lands when the block ends without an exception; on an
    exception the temporary file is removed and the old file stays. Text is UTF-8.

    The temporary is named ``.NAME.PID.RANDOM.tmp`` and locked while it is written. Before
    making its own, a writer removes the temporaries of the same file that no process holds
    locked and whose process is gone, or that have not changed for
    :data:`STALE_TEMPORARY_SECONDS`: those a killed writer left. A live writer's is kept.
    """
    name = str(path)
    fd = 1 if name == "-" else _descriptor(name)
    if fd is not None:
        with _descriptor_output(Path(name), fd, binary) as handle:
            yield handle
        return
    target = Path(path)
    try:
        st: os.stat_result | None = os.stat(target)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise _write_error(target, exc) from exc
    if st is not None and stat.S_ISDIR(st.st_mode):
        raise _write_error(target, IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR)))
    if st is not None and not stat.S_ISREG(st.st_mode):
        # A device, a FIFO or a socket: a rename would put a plain file in its place.
        with _direct_output(target, binary) as handle:
            yield handle
        return
    real = Path(os.path.realpath(target)) if os.path.islink(target) else target
    with _atomic_output(target, real, binary) as handle:
        yield handle


@contextlib.contextmanager
def _descriptor_output(target: Path, fd: int, binary: bool) -> Iterator[IO[Any]]:
    """Write to a descriptor of this process; 1 and 2 through ``sys.stdout``/``sys.stderr``,
    so that the text keeps its place among what else the process prints there."""
    stream = sys.stdout if fd == 1 else sys.stderr if fd == 2 else None
    try:
        if stream is not None:
            stream.flush()
            handle: IO[Any] = stream.buffer if binary else stream
            yield handle
            handle.flush()
            return
        with os.fdopen(os.dup(fd), "wb" if binary else "w", encoding=_encoding(binary)) as own:
            yield own
    except OSError as exc:
        raise _write_error(target, exc) from exc


@contextlib.contextmanager
def _direct_output(target: Path, binary: bool) -> Iterator[IO[Any]]:
    try:
        with open(target, "wb" if binary else "w", encoding=_encoding(binary)) as handle:
            yield handle
    except OSError as exc:
        raise _write_error(target, exc) from exc


@contextlib.contextmanager
def _atomic_output(target: Path, real: Path, binary: bool) -> Iterator[IO[Any]]:
    """Write ``real`` through a locked temporary beside it; errors name ``target``."""
    directory = real.parent if str(real.parent) else Path(".")
    _remove_stale_temporaries(directory, real.name)
    try:
        fd, tmp = _locked_temporary(directory, real.name)
    except OSError as exc:
        raise _write_error(target, exc) from exc
    try:
        # mkstemp makes the file private (0600); give it the mode a plain open() would.
        os.fchmod(fd, 0o666 & ~_umask())
        handle = os.fdopen(fd, "wb" if binary else "w", encoding=_encoding(binary))
    except BaseException as exc:
        os.close(fd)
        _discard(tmp)
        if isinstance(exc, OSError):
            raise _write_error(target, exc) from exc
        raise
    try:
        with handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
            # Renamed while still open, so the lock holds until the file is in place.
            os.replace(tmp, real)
    except BaseException as exc:
        _discard(tmp)
        if isinstance(exc, OSError):
            raise _write_error(target, exc) from exc
        raise


def _locked_temporary(directory: Path, name: str) -> tuple[int, str]:
    """A new temporary for ``name`` in ``directory``, locked; its descriptor and path."""
    while True:
        fd, tmp = tempfile.mkstemp(prefix=f".{name}.{os.getpid()}.", suffix=".tmp", dir=directory)
        if _fcntl is None:
            return fd, tmp
        try:
            _fcntl.flock(fd, _fcntl.LOCK_EX)
            if os.fstat(fd).st_nlink > 0:
                return fd, tmp
        except OSError:  # a file system without locks: the pid and the age still decide
            return fd, tmp
        # Another writer took it for stale between its creation and the lock: make another.
        os.close(fd)


def _remove_stale_temporaries(directory: Path, name: str) -> None:
    """Remove the temporaries of ``name`` that writers killed before their rename left."""
    pattern = re.compile(rf"\.{re.escape(name)}\.(\d+)\.[^.]+\.tmp")
    try:
        entries = list(os.scandir(directory))
    except OSError:
        return  # the write itself will say what is wrong with the directory
    for entry in entries:
        found = pattern.fullmatch(entry.name)
        if found is None:
            continue
        with contextlib.suppress(OSError):
            if not entry.is_file(follow_symlinks=False):
                continue
            fd = os.open(entry.path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
            try:
                if _fcntl is not None:
                    try:
                        _fcntl.flock(fd, _fcntl.LOCK_EX | _fcntl.LOCK_NB)
                    except BlockingIOError:
                        continue  # a live writer holds it
                age = time.time() - os.fstat(fd).st_mtime
                if age > STALE_TEMPORARY_SECONDS or not _process_alive(int(found.group(1))):
                    os.unlink(entry.path)
            finally:
                os.close(fd)


def _process_alive(pid: int) -> bool:
    if os.name != "posix":
        return True  # no way to ask without side effects: let the age decide
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError):
        return True  # someone else's process, or not a pid we can judge
    return True


def _discard(tmp: str) -> None:
    with contextlib.suppress(FileNotFoundError):
        os.unlink(tmp)


def _encoding(binary: bool) -> str | None:
    return None if binary else "utf-8"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _write_error(target: Path, exc: OSError) -> AgvcoordError:
    # An unwritable output (missing directory, a directory in the way, no permission) is
    # the user's to fix, not a bug: say which file and why.
    reason = exc.strerror or str(exc)
    if isinstance(exc, FileNotFoundError):
        reason += f" (the directory {str(target.parent)!r} must exist)"
    return AgvcoordError(f"{target}: cannot write the file: {reason}")
