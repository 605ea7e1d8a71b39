"""One way in and one way out for every file tcg-bt reads or writes, with limits.

Why a module of its own: models, demonstrations, trees and plots come from users,
other programs and other machines, so every reader must refuse the same hostile
inputs in the same way (an `InputError` naming the file, the line or field, and
what is wrong; the command line turns it into exit status 2) and every writer
must leave either the old file or the complete new one, never a torn one.

Reading (`read_bytes`, `read_text`, `CheckedReader`):
- only regular files: a FIFO, a device or a socket is refused before it is
  opened for reading (opening a FIFO would block for ever);
- at most `MAX_FILE_BYTES` (`tcg_bt.limits`);
- UTF-8 text, else an error giving the byte offset and the line, never the bytes;
- `CheckedReader` hands a file out piece by piece, each piece checked on the way (the
  YAML parser reads a model from it: its bytes are never whole in memory).

Writing (`atomic_write`): a unique temporary file in the target folder,
fsync of the file and of the folder, then rename. The target must be a regular
file or absent (a symlink, a folder or a device is refused), its mode is kept,
any OS error (missing or read-only folder, disk full) is an `InputError` and
leaves no temporary file behind. Several writers at once: the last complete
one wins, readers see the old file or a new complete one.

Folders (`staged_folder`): the files are written into a hidden temporary folder
beside the target, then moved into place (a folder that did not exist appears
whole, with one rename); any OS error removes the temporary folder and is an
`InputError` naming the target: nothing half-written is left behind.

One writer at a time (`exclusive_lock`): an advisory `fcntl.flock` on a hidden
lock file beside a path, for read-modify-write cycles such as `learn --update M
-o M`; a second writer waits for the first, then reads what it wrote.
"""
from __future__ import annotations

import codecs
import contextlib
import errno
import os
import shutil
import stat
import tempfile
from typing import Callable, Iterator

from .errors import InputError
from .limits import MAX_FILE_BYTES, token


def file_kind(mode: int) -> str:
    """What a file of this stat mode is, in words, for errors ("a folder", "a FIFO", ...)."""
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def check_regular(path: str | os.PathLike, what: str = "file") -> os.stat_result:
    """stat `path` (following symlinks); an `InputError` unless it is a readable regular file."""
    p = os.fspath(path)
    try:
        st = os.stat(p)
    except OSError as exc:
        raise InputError(f"cannot read {what}: {exc.strerror or exc}", p) from None
    if not stat.S_ISREG(st.st_mode):
        raise InputError(f"cannot read {what}: {file_kind(st.st_mode)}, expected a regular file", p)
    if st.st_size > MAX_FILE_BYTES:
        raise InputError(f"{what} is too large ({st.st_size} bytes, at most {MAX_FILE_BYTES})", p)
    return st


def read_bytes(path: str | os.PathLike, what: str = "file") -> bytes:
    """The bytes of a regular file of at most `MAX_FILE_BYTES`."""
    p = os.fspath(path)
    check_regular(p, what)
    try:
        # O_NONBLOCK: should the path have become a FIFO since the stat, open does not hang.
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise InputError(f"cannot read {what}: {exc.strerror or exc}", p) from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise InputError(f"cannot read {what}: {file_kind(st.st_mode)}, expected a regular file", p)
        chunks, size = [], 0
        # one read for a file that does not grow; files that say size 0 (/proc) read in 64 KiB
        want = min(st.st_size, MAX_FILE_BYTES) + 1 if st.st_size else 1 << 16
        if st.st_size:
            first = os.read(fd, want)
            if len(first) < want:   # short of what was asked: the end of the file was reached
                return first
            chunks.append(first)
            size = len(first)
            if size > MAX_FILE_BYTES:
                raise InputError(f"{what} is too large (more than {MAX_FILE_BYTES} bytes)", p)
        while True:
            chunk = os.read(fd, want)
            if not chunk:
                break
            size += len(chunk)
            if size > MAX_FILE_BYTES:
                raise InputError(f"{what} is too large (more than {MAX_FILE_BYTES} bytes)", p)
            chunks.append(chunk)
        return b"".join(chunks)
    except OSError as exc:
        raise InputError(f"cannot read {what}: {exc.strerror or exc}", p) from None
    finally:
        os.close(fd)


class CheckedReader:
    """A regular file of at most `MAX_FILE_BYTES` read piece by piece (`read(n)`, as libyaml
    reads its input), each piece checked as UTF-8 text on the way: a big file is never held
    whole. A fault (not UTF-8, grown beyond the limit, an OS error) ends the input there and
    is kept in `error`, an `InputError` with the offset and the line as `decode` gives it:
    whoever reads must raise `error` when it is set (`yaml_reading.load_yaml` does)."""

    def __init__(self, path: str | os.PathLike, what: str = "file") -> None:
        self.path = os.fspath(path)
        self.what = what
        self.error: InputError | None = None
        check_regular(self.path, what)
        try:
            self._fd = os.open(self.path, _OPEN_FLAGS)
        except OSError as exc:
            raise InputError(f"cannot read {what}: {exc.strerror or exc}", self.path) from None
        try:
            st = os.fstat(self._fd)
        except OSError as exc:
            self.close()
            raise InputError(f"cannot read {what}: {exc.strerror or exc}", self.path) from None
        if not _S_ISREG(st.st_mode):
            self.close()
            raise InputError(f"cannot read {what}: {file_kind(st.st_mode)}, expected a regular file",
                             self.path)
        self._size = 0              # bytes handed out
        self._lines = 0             # newlines in the checked bytes
        self._carry = b""           # the first bytes of a character the next piece ends

    def read(self, n: int = -1) -> bytes:
        if self._fd is None:
            return b""
        try:
            piece = os.read(self._fd, n if n > 0 else 1 << 16)
        except OSError as exc:
            return self._fail(InputError(f"cannot read {self.what}: {exc.strerror or exc}", self.path))
        if self._size + len(piece) > MAX_FILE_BYTES:
            return self._fail(InputError(f"{self.what} is too large (more than {MAX_FILE_BYTES} "
                                         "bytes)", self.path))
        data = self._carry + piece if self._carry else piece
        try:
            _, used = codecs.utf_8_decode(data, "strict", not piece)
        except UnicodeDecodeError as exc:
            offset = self._size - len(self._carry) + exc.start
            line = self._lines + data.count(b"\n", 0, exc.start) + 1
            return self._fail(InputError(f"not UTF-8 text: byte 0x{data[exc.start]:02x} at offset "
                                         f"{offset}", self.path, line))
        self._lines += data.count(b"\n", 0, used)
        self._carry = data[used:]
        self._size += len(piece)
        if not piece:
            self.close()
        return piece

    def _fail(self, error: InputError) -> bytes:
        self.error = error
        self.close()
        return b""

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


def decode(data: bytes, path: str | None) -> str:
    """UTF-8 text (a leading byte-order mark is dropped); else an error with offset and line."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise InputError(f"not UTF-8 text: byte 0x{data[exc.start]:02x} at offset {exc.start}",
                         path, line) from None
    return text[1:] if text.startswith("\ufeff") else text


_OPEN_FLAGS = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
_S_ISREG = stat.S_ISREG


def read_text(path: str | os.PathLike, what: str = "file") -> str:
    """A regular UTF-8 text file, checked as `read_bytes` and `decode` say.

    The common case (a regular file that is not empty, within the limit, read whole in one
    read, UTF-8) as `read_bytes` reads it, in one frame more (`_opened_text`); anything
    else, or any OSError, goes the careful way, which gives the error (demonstration sets
    are read file by file)."""
    p = os.fspath(path)
    try:
        st = os.stat(p)
        if _S_ISREG(st.st_mode) and 0 < st.st_size <= MAX_FILE_BYTES:
            text = _opened_text(p, _OPEN_FLAGS)
            if text is not None:
                return text
    except OSError:
        pass
    return decode(read_bytes(p, what), p)


_OPEN_LISTED = _OPEN_FLAGS | getattr(os, "O_NOFOLLOW", 0)


def read_listed_text(path: str, what: str = "file") -> str:
    """`read_text` of a file that a folder listing saw as a regular file, not a link (its
    directory entry said so): the stat before opening is spared, since only a stat could
    tell a device or a FIFO from it, and the listing did. Should the path have been replaced
    since, O_NOFOLLOW refuses a link, O_NONBLOCK does not hang on a FIFO, and the fstat
    after opening sees anything else: all of these go `read_text`'s careful way."""
    text = _opened_text(path, _OPEN_LISTED)
    return read_text(path, what) if text is None else text


def _opened_text(p: str, flags: int) -> str | None:
    """The text of a regular file that is not empty, within the limit, read whole in one
    read and UTF-8, with `flags`; None for anything else (the caller goes the careful way)."""
    try:
        fd = os.open(p, flags)
        try:
            st = os.fstat(fd)
            size = st.st_size
            data = os.read(fd, size + 1) if _S_ISREG(st.st_mode) and 0 < size <= MAX_FILE_BYTES \
                else None
        finally:
            os.close(fd)
        if data is not None and len(data) <= size:      # short of what was asked: all of it
            text = data.decode("utf-8")
            return text[1:] if text.startswith("\ufeff") else text
    except (OSError, UnicodeDecodeError):
        pass
    return None


def _fsync_dir(folder: str) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return                      # a platform or file system without folder fsync
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write(path: str | os.PathLike, data: str | bytes, what: str = "file") -> None:
    """Write `data` to `path` so that the path holds the old or the complete new content.

    See the module docstring; any failure is an `InputError` naming `path`.
    """
    p = os.fspath(path)
    payload = data.encode("utf-8") if isinstance(data, str) else data
    folder = os.path.dirname(os.path.abspath(p))
    mode = None
    try:
        st = os.lstat(p)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise InputError(f"cannot write {what}: {exc.strerror or exc}", p) from None
    if st is not None:
        if stat.S_ISLNK(st.st_mode):
            raise InputError(f"cannot write {what}: it is a symbolic link; refusing to replace it", p)
        if not stat.S_ISREG(st.st_mode):
            raise InputError(f"cannot write {what}: it is {file_kind(st.st_mode)}; refusing to replace it", p)
        mode = stat.S_IMODE(st.st_mode)
    if not os.path.isdir(folder):
        raise InputError(f"cannot write {what}: folder {token(os.path.dirname(p) or '.')} does not exist", p)
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{os.path.basename(p)}.", suffix=".tmp", dir=folder)
        try:
            view = memoryview(payload)
            while view:
                n = os.write(fd, view)
                view = view[n:]
            if mode is None:            # a new file: the mode open() would give it (umask)
                umask = os.umask(0)
                os.umask(umask)
                mode = 0o666 & ~umask
            os.fchmod(fd, mode)
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, p)
        tmp = None
        _fsync_dir(folder)
    except OSError as exc:
        reason = "disk full" if exc.errno == errno.ENOSPC else (exc.strerror or str(exc))
        raise InputError(f"cannot write {what}: {reason}", p) from None
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass


def _os_reason(exc: OSError) -> str:
    return "disk full" if exc.errno == errno.ENOSPC else (exc.strerror or str(exc))


def check_folder_target(path: str | os.PathLike, what: str = "folder", fld: str | None = None) -> None:
    """An `InputError` unless `path` is an existing folder or could be made one: not empty,
    not a file, not under a file, a name the file system takes."""
    p = os.fspath(path)
    if not p:
        raise InputError(f"cannot write {what}: an empty folder name", field=fld)
    _anchor(p, what)


def _anchor(p: str, what: str) -> tuple[str, list[str]]:
    """The nearest existing folder at or above `p`, and the names below it to be made."""
    missing: list[str] = []
    here = os.path.abspath(p)
    while True:
        try:
            st = os.stat(here)
        except (FileNotFoundError, NotADirectoryError):      # missing, or under a file
            parent, name = os.path.split(here)
            if not name or parent == here:
                raise InputError(f"cannot write {what}: no folder to write into", p) from None
            missing.append(name)
            here = parent
            continue
        except OSError as exc:          # a name too long, a loop of links, no permission
            raise InputError(f"cannot write {what}: {_os_reason(exc)}", p) from None
        if not stat.S_ISDIR(st.st_mode):
            kind = "a file" if stat.S_ISREG(st.st_mode) else file_kind(st.st_mode)
            if not missing:
                raise InputError(f"cannot write {what}: it is {kind}, expected a folder", p)
            raise InputError(f"cannot write {what}: {here} is {kind}, not a folder", p)
        return here, missing[::-1]


@contextlib.contextmanager
def staged_folder(path: str | os.PathLike, what: str = "folder", fld: str | None = None
                  ) -> Iterator[str]:
    """Yield a temporary folder to write the content of folder `path` into; on success its
    files are moved into `path` (made if need be), on any failure it is removed. An OS
    error on the way is an `InputError` naming `path` and the reason."""
    p = os.fspath(path)
    check_folder_target(p, what, fld)
    anchor, missing = _anchor(p, what)
    try:
        tmp = tempfile.mkdtemp(prefix=".tcg-bt-", suffix=".tmp", dir=anchor)
    except OSError as exc:
        raise InputError(f"cannot write {what}: {_os_reason(exc)}", p) from None
    try:
        staging = os.path.join(tmp, *missing)
        os.makedirs(staging, exist_ok=True)
        yield staging
        if missing:
            top = os.path.join(anchor, missing[0])
            if not os.path.lexists(top):
                os.rename(os.path.join(tmp, missing[0]), top)      # the new folder, whole
            else:                                                   # made meanwhile: merge
                _merge(os.path.join(tmp, missing[0]), top)
        else:
            _merge(tmp, anchor)
    except OSError as exc:
        raise InputError(f"cannot write {what}: {_os_reason(exc)}", p) from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _merge(src: str, dst: str) -> None:
    """Move the entries of folder `src` into folder `dst` (files replace files of their name)."""
    for entry in sorted(os.listdir(src)):
        a, b = os.path.join(src, entry), os.path.join(dst, entry)
        if os.path.isdir(a) and not os.path.islink(a):
            if os.path.lexists(b):
                if not os.path.isdir(b):
                    raise OSError(errno.EEXIST, f"{b} exists and is not a folder")
                _merge(a, b)
            else:
                os.rename(a, b)
        else:
            if os.path.isdir(b):
                raise OSError(errno.EISDIR, f"{b} is a folder")
            os.replace(a, b)


@contextlib.contextmanager
def exclusive_lock(path: str | os.PathLike, what: str = "file",
                   waiting: Callable[[str], None] | None = None) -> Iterator[None]:
    """Hold an exclusive advisory lock for `path` (`fcntl.flock` on the hidden file
    `.NAME.lock` beside it) while the body runs: another holder waits until it is released.
    `waiting(message)` is called once when the lock is held by someone else. The lock file
    is removed on release; a waiter that then holds a removed file's lock tries again, so
    two holders never overlap. An OS error is an `InputError` naming `path`."""
    import fcntl
    p = os.fspath(path)
    folder, name = os.path.split(os.path.abspath(p))
    lock = os.path.join(folder, f".{name}.lock")
    told = False
    while True:
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o644)
        except OSError as exc:
            raise InputError(f"cannot lock {what}: {_os_reason(exc)}", p) from None
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                if waiting is not None and not told:
                    waiting(f"{p}: waiting for another writer of this {what} to finish")
                    told = True
                fcntl.flock(fd, fcntl.LOCK_EX)
            try:
                same = os.path.samestat(os.fstat(fd), os.stat(lock))
            except FileNotFoundError:
                same = False
        except OSError as exc:
            os.close(fd)
            raise InputError(f"cannot lock {what}: {_os_reason(exc)}", p) from None
        if same:
            break
        os.close(fd)            # the holder before removed this lock file: take the new one
    try:
        yield
    finally:
        try:
            os.unlink(lock)
        except OSError:
            pass
        os.close(fd)
