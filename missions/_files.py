"""File helpers: atomic writes (a reader sees the old file or the whole new one, never a part)
and reading a text file with its decoding error named.

The data goes to a temporary file in the target's directory (same file system), is flushed and
fsynced, then ``os.replace`` swaps it in; on any failure the temporary file is removed and the
old file is untouched. Other packages reuse :func:`write_atomically` for their outputs.
"""

from __future__ import annotations

import errno
import os
import tempfile
from pathlib import Path

from missions.errors import MissionFileError

#: Mode of a newly created file (an existing file keeps its own).
_NEW_FILE_MODE = 0o644


def write_atomically(path: str | os.PathLike[str], data: str | bytes, *, encoding: str = "utf-8") -> Path:
    """Write ``data`` to ``path`` atomically; text is written with ``\\n`` line ends as given. A
    missing folder is a :class:`FileNotFoundError` naming ``path`` (not the temporary file)."""
    path = Path(path)
    check_folder(path)
    payload = data.encode(encoding) if isinstance(data, str) else data
    try:
        mode = path.stat().st_mode & 0o7777
    except FileNotFoundError:
        mode = _NEW_FILE_MODE
    fd, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(payload)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(temporary, mode)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    _sync_directory(path.parent)
    return path


def check_folder(path: str | os.PathLike[str]) -> None:
    """Refuse, naming ``path``, a file whose folder does not exist (:class:`FileNotFoundError`)."""
    folder = Path(path).parent
    if not folder.is_dir():
        raise FileNotFoundError(errno.ENOENT, f"its folder {folder} does not exist", str(path))


def _sync_directory(directory: Path) -> None:
    """Make the rename itself durable where the platform allows opening a directory."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def read_text(path: str | os.PathLike[str]) -> str:
    """The UTF-8 text of ``path`` (a byte-order mark is dropped); not UTF-8 is a :class:`MissionFileError`."""
    try:
        return Path(path).read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise MissionFileError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from exc
