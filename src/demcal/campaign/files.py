"""Files a campaign writes: checked before any simulation, written whole or not at all.

:func:`check_writable` runs before ``demcal calibrate`` starts a worker: the output folder
and the store's folder must be writable (a real write, which catches read-only file
systems and permissions that ``os.access`` misses, for root too) and have room. It
writes nothing that stays: a refused command leaves no folder and no file behind.
:func:`atomic_write` writes a file through a temporary file in the same folder and an
``os.replace``, so a full disk or a kill mid-write never leaves half a report.
"""

from __future__ import annotations

import errno
import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

from demcal.errors import InputError

#: free space a campaign needs on the disk of its output folder and of its store [bytes]:
#: a quick campaign writes ~3 MB (measured: 1.0 MB on the stand-in test, of which the
#: store 0.13 MB and the report with its figures 0.7 MB; each validation pile adds its
#: picture, 0.2 MB, twice with the report's copy, and its final state, 0.13 MB); the
#: margin covers faithful campaigns and SQLite's write-ahead log
MIN_FREE_BYTES = 64 * 2**20

_REASONS = {
    errno.EROFS: "read-only file system",
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted",
    errno.ENOSPC: "no space left on the device",
    errno.EDQUOT: "disk quota exceeded",
}


def reason(exc: OSError) -> str:
    """A short, plain reason for an OSError of a write."""
    return _REASONS.get(exc.errno, exc.strerror or str(exc))


def _existing_ancestor(folder: Path) -> Path:
    p = folder.absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def check_writable(folder, field: str, need: int | None = None) -> None:
    """Raise :class:`InputError` (``field``) unless ``folder`` can be created and written
    and its disk has ``need`` bytes free (default :data:`MIN_FREE_BYTES`).

    The probe is a temporary file written, flushed to disk and removed in ``folder`` or,
    when it does not exist yet, in its nearest existing parent (created folders would
    be left behind by a refusal).
    """
    need = MIN_FREE_BYTES if need is None else need
    folder = Path(folder)
    base = _existing_ancestor(folder)
    if not base.is_dir():
        raise InputError(field, f"{base} is a file, not a folder")
    fd = path = None
    try:
        fd, path = tempfile.mkstemp(prefix=".demcal-write-test-", dir=base)
        os.write(fd, b"\0" * 4096)
        os.fsync(fd)
    except OSError as exc:
        where = folder if base == folder.absolute() else f"{base} (to create {folder})"
        raise InputError(field, f"cannot write in {where}: {reason(exc)}") from None
    finally:
        if fd is not None:
            os.close(fd)
        if path is not None:
            try:
                os.unlink(path)
            except OSError:
                pass
    free = shutil.disk_usage(base).free
    if free < need:
        raise InputError(field, f"only {free / 2**20:.1f} MiB free on the disk of {base}; a "
                         f"campaign needs at least {need / 2**20:.0f} MiB there (store, "
                         "pictures, report)")


@contextmanager
def atomic_open(path, mode: str = "w", **kw):
    """``open`` for writing through a temporary file that replaces ``path`` on success
    (on failure ``path`` is untouched and the temporary file removed)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, mode, **kw) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def atomic_write(path, data: str | bytes, encoding: str = "utf-8") -> Path:
    """Write ``data`` to ``path`` whole or not at all (see :func:`atomic_open`)."""
    if isinstance(data, str):
        with atomic_open(path, "w", encoding=encoding) as fh:
            fh.write(data)
    else:
        with atomic_open(path, "wb") as fh:
            fh.write(data)
    return Path(path)
