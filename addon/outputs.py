"""An output folder whose files appear whole or not at all, and whose readings.json comes last.

:class:`OutputFolder` is what the command line writes through. Each file is written under a temporary
name in the folder itself (``.NAME.PID-HEX.part.EXT``: hidden, with the final extension so writers that
choose the format by it still do), flushed to disk (``fsync``) and renamed into place (``os.replace``,
atomic on POSIX and Windows): a reader, a kill or a full disk never leaves a truncated file under a final
name, and a file's previous version stays until its new one is complete. The folder keeps the list of
the files of its own run; :meth:`OutputFolder.finish` writes ``readings.json`` last, naming exactly those,
after :meth:`OutputFolder.remove_stale` has removed the files an earlier run wrote for this run's observers
and this run did not (so no plot beside readings.json is older than it).
The previous run's readings.json is removed just before this run's first file replaces anything, so a
readings.json on disk never names a file of another run (a run that fails before its readings.json
leaves none).

A write that fails (disk full, quota, file size limit, permissions) raises OSError naming the file and
the operating system's reason; the temporary file is removed and files written before it are kept.
Writers that report failure without a reason (OpenImageIO on a full disk) are asked again by the
operating system: a short probe write to the temporary file gives its errno.

Two runs into one folder: while an :class:`OutputFolder` is open it holds an exclusive lock on the
folder's ``.etendue.lock`` (``flock``, released by the kernel however the process ends), so a second run
is refused at once with a message naming the first one's process; temporary files left by a killed run
are removed when the next run takes the lock. Where ``fcntl`` is missing (Windows) there is no lock and
two runs can interleave their files, each file still whole.
"""

import json
import os
import re
import secrets
from contextlib import contextmanager
from pathlib import Path

try:
    import fcntl
except ImportError:  # Windows: no advisory lock (module docstring)
    fcntl = None

READINGS = "readings.json"
_LOCK = ".etendue.lock"
_TEMPORARY = re.compile(r"^\..+\.\d+-[0-9a-f]{8}\.part(\.[^.]*)?$")
_PROBE_BYTES = 1 << 16


class OutputFolder:
    """A folder (created if missing) that writes files atomically and lists them; a context manager."""

    def __init__(self, path):
        self.path = Path(path)
        self.files = []
        self.path.mkdir(parents=True, exist_ok=True)
        self._lock = self._take_lock()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        """Release the folder's lock (the files stay)."""
        if self._lock is not None:
            self._lock.close()
            self._lock = None

    def _take_lock(self):
        if fcntl is None:
            return None
        lock = open(self.path / _LOCK, "a+")
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            lock.seek(0)
            owner = lock.read().strip() or "unknown"
            lock.close()
            raise OSError(f"{self.path} is being written by another Étendue run (process {owner}): "
                          "wait for it or choose another --out") from None
        lock.seek(0)
        lock.truncate()
        lock.write(str(os.getpid()))
        lock.flush()
        for leftover in self.path.iterdir():  # no other run holds the folder: these are a killed run's
            if _TEMPORARY.match(leftover.name):
                leftover.unlink(missing_ok=True)
        return lock

    def write(self, name, writer):
        """Write file ``name`` by calling ``writer(temporary_path)``, then rename it into place.

        Returns the final path. OSError (naming ``name`` and the reason) if the writer or the disk fails;
        any other exception of the writer propagates; in both cases the temporary file is removed.
        """
        final = self.path / name
        temporary = self.path / f".{name}.{os.getpid()}-{secrets.token_hex(4)}.part{final.suffix}"
        try:
            writer(temporary)
            self._replace(temporary, name)
        except OSError as error:
            reason = _reason(error, temporary)
            temporary.unlink(missing_ok=True)
            raise OSError(f"cannot write {final}: {reason}") from None
        except BaseException:
            temporary.unlink(missing_ok=True)
            raise
        return final

    def _replace(self, written, name):
        """Flush ``written`` to disk and rename it to ``name``. Before the run's first file replaces
        anything, the previous run's readings.json goes: it would name files no longer its own."""
        with open(written, "rb+") as handle:
            os.fsync(handle.fileno())
        if not self.files and name != READINGS:
            (self.path / READINGS).unlink(missing_ok=True)
        os.replace(written, self.path / name)
        if name not in self.files:
            self.files.append(name)

    def write_text(self, name, text):
        return self.write(name, lambda path: path.write_text(text, encoding="utf-8"))

    def write_exr(self, name, channels):
        """A float32 EXR of ``channels`` ({name: (ny, nx) array}, top row first; :mod:`.exr`)."""
        from .exr import write_exr

        return self.write(name, lambda path: write_exr(path, channels))

    @contextmanager
    def staging(self):
        """A private folder inside this one for a writer that produces several files by itself; move
        each into place with :meth:`adopt` (same filesystem: the rename is atomic). Removed at exit."""
        stage = self.path / f".stage.{os.getpid()}-{secrets.token_hex(4)}.part"
        stage.mkdir()
        try:
            yield stage
        finally:
            for leftover in stage.iterdir():
                leftover.unlink()
            stage.rmdir()

    def adopt(self, path):
        """Move a complete file written in :meth:`staging` into place under its own name; its path here."""
        path = Path(path)
        self._replace(path, path.name)
        return self.path / path.name

    def remove_stale(self, names):
        """Remove the files ``names`` that this run did not write: the outputs named after this run's
        observers (a plot, a power map, the camera's EXR) that a reused folder keeps from an earlier run
        while this run's observer failed or was not run. Other files are never touched. Returns the names
        removed."""
        stale = [name for name in dict.fromkeys(names) if name not in self.files and (self.path / name).is_file()]
        for name in stale:
            (self.path / name).unlink(missing_ok=True)
        return stale

    def finish(self, document):
        """Write ``document`` as readings.json, last, with ``files``: the files of this run (in order)."""
        document = dict(document, files=list(self.files))
        return self.write_text(READINGS, json.dumps(document, indent=2))


def _reason(error, temporary):
    """The operating system's reason for a failed write: the error's own, else a probe write's."""
    if error.strerror:
        return error.strerror
    try:
        with open(temporary, "ab") as probe:
            probe.write(bytes(_PROBE_BYTES))
            probe.flush()
            os.fsync(probe.fileno())
    except OSError as probed:
        return probed.strerror or str(probed)
    return str(error) or "the writer gave no reason"
