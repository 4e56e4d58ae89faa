"""Every file this project writes: a temporary file in the target's folder,
renamed over the target only once fully written, so a failure never leaves a
partial file and never touches an existing one. (No fsync: the guarantee is
against failed writes and killed processes, as with Blender's own saving.)

The targets are checked before any work (not empty, not a folder, not a FIFO,
the folder writable, the name not too long, not another user's file in a
sticky shared folder), since a rename that fails after a long render wastes
it. Several outputs of one job are renamed together: all or none, and the
folders a batch made for them (``OutputBatch.folder``) go again when it fails or
is interrupted, so a failed run leaves nothing it created. A new file
gets the mode the umask gives (``0o666 & ~umask``, not mkstemp's 0600) and a
replaced file keeps its mode. SIGTERM and SIGHUP unwind like SIGINT, so an
interrupted write leaves no temporary file behind.
"""
from __future__ import annotations

import contextlib
import os
import secrets
import signal
import stat

from ..strands import HairError
from .safe_input import kind_of

TEMP_PREFIX = ".~"
_live: set = set()  # temporaries made and not yet renamed or removed


class Interrupted(KeyboardInterrupt):
    """SIGTERM/SIGHUP turned into an exception, so ``finally`` blocks clean up."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def name_max(folder: str) -> int:
    """The longest file name, in bytes, ``folder`` allows (255 where it cannot say)."""
    try:
        return os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError, AttributeError):
        return 255


def check_folder_for(folder: str, name: str, where: str, missing: str, not_folder: str, what: str = "file") -> None:
    """``folder`` exists, is a folder and allows a name as long as ``name``: else a HairError
    naming ``where`` (``missing``, ``not_folder``: what to say when it is absent or a file)."""
    try:
        is_folder = stat.S_ISDIR(os.stat(folder).st_mode)
    except (FileNotFoundError, NotADirectoryError):
        raise HairError(missing, where) from None
    except OSError as exc:
        raise HairError(f"cannot write here ({exc.strerror})", where) from None
    if not is_folder:
        raise HairError(not_folder, where)
    limit = name_max(folder)
    if len(os.fsencode(name)) > limit:
        raise HairError(f"the {what} name is longer than the {limit} bytes this folder allows", where)


def check_target(path: str, label: str = "output") -> str:
    """Refuse an output path the final rename would fail on; returns ``path``."""
    if not path:
        raise HairError("the output path is empty", label)
    name = os.path.basename(path)
    if path.endswith(("/", os.sep)) or name in ("", ".", ".."):
        raise HairError("names a folder, not a file", path)
    folder = os.path.dirname(os.path.abspath(path))
    check_folder_for(folder, name, path, "output folder does not exist", "output folder does not exist")
    try:
        target = os.stat(path)
    except FileNotFoundError:
        target = None
    except OSError as exc:
        raise HairError(f"cannot write here ({exc.strerror})", path) from None
    if target is not None and not stat.S_ISREG(target.st_mode):
        raise HairError(f"is {kind_of(target.st_mode)}; give a file name", path)
    if not os.access(folder, os.W_OK | os.X_OK):
        raise HairError("cannot write here (the folder is not writable)", path)
    if target is not None and sticky_blocks(folder, os.lstat(path)):
        raise HairError("belongs to another user in a sticky shared folder and cannot be replaced; "
                        "write to another name", path)
    return path


def check_folder(path: str, label: str) -> str:
    """Refuse an output folder (``--out DIR``) a run could not write into or make: it is a
    folder that can be written, or it does not exist and its nearest existing parent is one.
    Nothing is made here (OutputBatch.folder makes it). Returns ``path``."""
    if not path:
        raise HairError("the folder path is empty", label)
    try:
        info = os.stat(path)
    except FileNotFoundError:
        info = None
    except NotADirectoryError:
        raise HairError(f"{label} cannot be made here (a folder in the path is a file)", path) from None
    except OSError as exc:
        raise HairError(f"{label} cannot be used ({exc.strerror})", path) from None
    if info is not None:
        if not stat.S_ISDIR(info.st_mode):
            kind = "a file" if stat.S_ISREG(info.st_mode) else kind_of(info.st_mode)
            raise HairError(f"{label} is {kind}, not a folder", path)
        if not os.access(path, os.W_OK | os.X_OK):
            raise HairError(f"{label} is a folder this user cannot write into", path)
        return path
    if os.path.lexists(path):
        raise HairError(f"{label} is a link to nothing, not a folder", path)
    missing, parent = [], os.path.abspath(path)
    while not os.path.exists(parent):
        if os.path.lexists(parent):
            raise HairError(f"{label} cannot be made here ({parent} is a link to nothing)", path)
        missing.append(os.path.basename(parent))
        parent = os.path.dirname(parent)
    if not os.path.isdir(parent):
        raise HairError(f"{label} cannot be made here ({parent} is a file, not a folder)", path)
    if not os.access(parent, os.W_OK | os.X_OK):
        raise HairError(f"{label} cannot be made here ({parent} is not writable)", path)
    limit = name_max(parent)
    for name in missing:
        if len(os.fsencode(name)) > limit:
            raise HairError(f"{label} cannot be made here (a name longer than the {limit} bytes a folder allows)",
                            path)
    return path


def _identity(path: str):
    """(device, inode) of ``path``, links followed; None where it cannot be stat'ed."""
    try:
        info = os.stat(path)
    except OSError:
        return None
    return info.st_dev, info.st_ino


def inside(path: str, folder: str) -> bool:
    """Whether ``path`` (made or not) is ``folder`` or lies anywhere under it, links followed."""
    target = _identity(folder)
    if target is None:
        return False
    probe = os.path.abspath(path)
    while not os.path.exists(probe) and os.path.dirname(probe) != probe:
        probe = os.path.dirname(probe)
    probe = os.path.realpath(probe)
    while _identity(probe) != target:
        if os.path.dirname(probe) == probe:
            return False
        probe = os.path.dirname(probe)
    return True


def check_outside(outputs, folder: str, what: str) -> None:
    """Refuse an output file that would land in ``folder`` (or under it): a run's baselines and
    pictures are not replaced by its reports. ``outputs``: (path, label) pairs, None skipped."""
    for path, label in outputs:
        if path and inside(os.path.dirname(os.path.abspath(path)), folder):
            raise HairError(f"{label} is inside {what}; write it elsewhere", path)


def sticky_blocks(folder: str, target: os.stat_result) -> bool:
    """In a sticky folder (/tmp) only the owner of the entry (``target``, from lstat: a
    link is replaced, not what it points to) or of the folder may rename over it."""
    euid = os.geteuid() if hasattr(os, "geteuid") else 0
    info = os.stat(folder)
    return bool(info.st_mode & stat.S_ISVTX) and euid != 0 and euid not in (target.st_uid, info.st_uid)


def same_file(a: str, b: str) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.realpath(a) == os.path.realpath(b)


def check_distinct(outputs, inputs=()) -> None:
    """Refuse an output that is an input, or two outputs that are one file.
    ``outputs``: (path, label) pairs, None paths skipped; ``inputs``: paths."""
    given = [(path, label) for path, label in outputs if path]
    for i, (path, label) in enumerate(given):
        for source in inputs:
            if same_file(path, source):
                raise HairError(f"{label} is an input of this command; write to another file", path)
        for other, other_label in given[:i]:
            if same_file(path, other):
                raise HairError(f"{label} is the same file as {other_label}", path)


def _temp_path(path: str, suffix: str) -> str:
    """A fresh name beside ``path`` that fits the folder's name limit however long ``path``'s is."""
    folder, name = os.path.split(os.path.abspath(path))
    token = "." + secrets.token_hex(4)
    room = name_max(folder) - len(TEMP_PREFIX) - len(token) - len(os.fsencode(suffix))
    stem = os.fsencode(name)[:max(room, 0)].decode("utf-8", "ignore")
    return os.path.join(folder, TEMP_PREFIX + stem + token + suffix)


class OutputBatch:
    """Outputs staged as temporaries and renamed together by ``commit``."""

    def __init__(self):
        self._staged = []  # (temporary, target, mode)
        self._made = []    # folders made for the outputs, outermost first: removed unless committed

    def folder(self, path: str, label: str = "output") -> str:
        """Make the folder ``path`` and its missing parents for outputs of this batch; they are
        removed again (when empty) should the batch not be committed. Returns ``path``."""
        missing, probe = [], os.path.abspath(path)
        while not os.path.isdir(probe):
            missing.append(probe)
            parent = os.path.dirname(probe)
            if parent == probe:
                break
            probe = parent
        for folder in reversed(missing):
            try:
                os.mkdir(folder)
            except FileExistsError:
                if not os.path.isdir(folder):
                    raise HairError(f"{label} cannot be made here ({folder} is not a folder)", path) from None
                continue
            except OSError as exc:
                raise HairError(f"{label} cannot be made here ({exc.strerror})", path) from None
            self._made.append(folder)
        return path

    def add(self, path: str, suffix: str = "", label: str = "output") -> str:
        """An empty temporary for ``path`` (after ``check_target``); write it, by name."""
        check_target(path, label)
        if any(same_file(path, target) for _, target, _ in self._staged):
            raise HairError("is given twice as an output", path)
        try:
            mode = os.stat(path).st_mode & 0o777
        except OSError:
            mode = None
        for _ in range(16):
            tmp = _temp_path(path, suffix)
            try:
                fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666)
            except FileExistsError:
                continue
            except OSError as exc:
                raise HairError(f"cannot write here ({exc.strerror})", path) from None
            _live.add(tmp)
            try:
                if mode is None:
                    mode = os.fstat(fd).st_mode & 0o777  # 0o666 & ~umask, from the kernel
            finally:
                os.close(fd)
            self._staged.append((tmp, path, mode))
            return tmp
        raise HairError("cannot find a free temporary name beside it", path)

    def commit(self) -> None:
        """Rename every temporary over its target; on a failure put back what was
        replaced (from hard links made just before, where the file system allows them)."""
        done, backups = [], []  # done: (target, backup of its old file or None, existed)
        current = None
        try:
            for tmp, path, mode in self._staged:
                current = path
                check_target(path)
                os.chmod(tmp, mode)  # a library may have written a new file under the name
                existed = os.path.exists(path)
                backup = _backup(path) if existed and len(self._staged) > 1 else None
                backups.append(backup)
                os.replace(tmp, path)
                _live.discard(tmp)
                done.append((path, backup, existed))
        except (OSError, HairError) as exc:
            for path, backup, existed in reversed(done):
                with contextlib.suppress(OSError):
                    if backup:
                        os.replace(backup, path)
                    elif not existed:
                        os.unlink(path)
            if isinstance(exc, HairError):
                raise
            raise HairError(f"cannot replace the file ({exc.strerror})", current) from None
        finally:
            for backup in filter(None, backups):
                _remove(backup)
        self._staged.clear()
        self._made.clear()      # committed: the folders stay

    def discard(self) -> None:
        """Remove the temporaries, and the folders made for them unless committed."""
        for tmp, _, _ in self._staged:
            _remove(tmp)
        self._staged.clear()
        for folder in reversed(self._made):
            with contextlib.suppress(OSError):
                os.rmdir(folder)        # only when empty: never what another process put there
        self._made.clear()


def _backup(path: str):
    """A hard link to ``path``'s current file (None where links are not allowed)."""
    name = _temp_path(path, ".old")
    try:
        os.link(path, name)
    except OSError:
        return None
    _live.add(name)
    return name


def _remove(path: str) -> None:
    with contextlib.suppress(OSError):
        os.unlink(path)
    _live.discard(path)


@contextlib.contextmanager
def staged_outputs():
    """An OutputBatch, committed when the block succeeds, its temporaries removed either way."""
    batch = OutputBatch()
    try:
        yield batch
        batch.commit()
    finally:
        batch.discard()


@contextlib.contextmanager
def replaced_on_success(path: str, suffix: str = "", label: str = "output"):
    """Yield a temporary path beside ``path``; rename it over ``path`` on success."""
    with staged_outputs() as batch:
        yield batch.add(path, suffix, label)


@contextlib.contextmanager
def atomic_open(path: str, label: str = "output"):
    """Yield a binary file object; on success it replaces ``path``."""
    with replaced_on_success(path, "", label) as tmp:
        try:
            with open(tmp, "wb") as handle:
                yield handle
        except OSError as exc:
            raise HairError(f"cannot write ({exc.strerror})", path) from None


def _on_signal(signum, frame):
    for tmp in list(_live):
        _remove(tmp)
    raise Interrupted(signum)


@contextlib.contextmanager
def interrupts_unwind(signals=("SIGTERM", "SIGHUP")):
    """For one CLI run: these signals raise Interrupted (after removing the live
    temporaries) instead of killing the process where it stands."""
    previous = {}
    for name in signals:
        number = getattr(signal, name, None)
        if number is None:
            continue
        try:
            previous[number] = signal.signal(number, _on_signal)
        except ValueError:  # not the main thread: leave the signals alone
            break
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)
