"""Outputs that are either complete or absent: write to a temporary file beside the target,
then rename over it (atomic on one filesystem), so a crash or kill never leaves half a file."""
import contextlib
import hashlib
import os
import tempfile

__all__ = ["TEMP_PREFIX", "remove_stale", "replacing", "write_atomic", "sha256"]

TEMP_PREFIX = ".tmp-"


def _temp_prefix():
    return f"{TEMP_PREFIX}{os.getpid()}-"  # the owner's pid tells a stale file from a live one


def remove_stale(folder):
    """Deletes temporary files in `folder` left by processes that no longer run (a killed batch)."""
    for name in os.listdir(folder):
        pid = name[len(TEMP_PREFIX):].split("-", 1)[0] if name.startswith(TEMP_PREFIX) else ""
        if pid.isdigit() and not _alive(int(pid)):
            os.unlink(os.path.join(folder, name))


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


@contextlib.contextmanager
def replacing(path):
    """Yields a temporary path beside `path`; renames it over `path` if the block succeeds."""
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=_temp_prefix(), suffix=os.path.basename(path))
    os.close(fd)
    try:
        yield tmp
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the file the usual mode
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_atomic(path, data):
    """Writes text or bytes to `path` atomically."""
    with replacing(path) as tmp, open(tmp, "w" if isinstance(data, str) else "wb") as f:
        f.write(data)


def sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()
