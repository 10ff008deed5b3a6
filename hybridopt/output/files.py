"""Files: atomic writes, CSV and JSON, reading solution CSVs back, and output-dir safety.

Every file is written to a temporary name in its directory and moved into place, so a reader
never sees half a file; it gets the user's umask. Only regular files are read, and only up to a
size cap. An output directory keeps a manifest ``.hybridopt.json`` of the files hybridopt wrote
there; a file that exists but is not in it was written by someone else and is not overwritten
unless asked (``--force``). The manifest is a journal: before a run writes anything it lists
the run's files as pending (and removes the previous run's), and only after the last file it
marks the run complete — so an interrupted run never locks out a re-run, and a directory never
holds a mix of two runs. A lock file (``.hybridopt.lock``, held with ``flock``, released by the
kernel even after ``kill -9``) refuses a second run into the same directory.
"""

from __future__ import annotations

import csv
import errno
import io as _io
import json
import math
import os
import re
import stat
import sys
import tempfile
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hybridopt.errors import InputError, OutputError

MANIFEST = ".hybridopt.json"
LOCK = ".hybridopt.lock"
#: the largest CSV and summary.json read back (a solution of 2e6 variables is well below)
MAX_CSV_BYTES = 512_000_000
MAX_JSON_BYTES = 64_000_000
_PLAIN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,99}$")


class ReadError(InputError):
    """A file that is not a regular file, too large, or unreadable; ``reason`` omits the path."""

    def __init__(self, path: Path, reason: str):
        super().__init__(f"{path}: {reason}")
        self.reason = reason


def read_regular(path: str | Path, limit: int, what: str = "file") -> bytes:
    """Return the bytes of the regular file ``path``, refusing FIFOs, devices and files over ``limit``.

    The file is opened without blocking (a FIFO never hangs) and checked before it is read.
    """
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError:
        raise ReadError(path, "file not found") from None
    except OSError as exc:
        raise ReadError(path, f"cannot read the file ({exc.strerror})") from None
    info = os.fstat(fd)
    if not stat.S_ISREG(info.st_mode):
        os.close(fd)
        if stat.S_ISDIR(info.st_mode):
            raise ReadError(path, f"expected {what}, found a directory")
        raise ReadError(path, f"expected {what}, found a FIFO, socket or device (only regular "
                        "files are read)")
    with os.fdopen(fd, "rb") as fh:
        if info.st_size > limit:
            raise ReadError(path, f"expected {what} of at most {limit} bytes, found {info.st_size} bytes")
        try:
            data = fh.read(limit + 1)
        except OSError as exc:
            raise ReadError(path, f"cannot read the file ({exc.strerror})") from None
    if len(data) > limit:
        raise ReadError(path, f"expected {what} of at most {limit} bytes, found more")
    return data


def plain_name_problem(name: str) -> str | None:
    """Return why ``name`` cannot name files and directories (None for a plain name)."""
    if _PLAIN.match(name):
        return None
    if len(name) > 100:
        return f"expected a name of at most 100 characters, found {len(name)}"
    return (f"expected a plain name (letters, digits, '.', '_', '-'; not starting with '.' or "
            f"'-'; no '/'), found {name!r}")


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temporary file + rename), with the user's umask.

    A failure (read-only directory, full disk) is an :class:`OutputError` naming the file.
    """
    path = Path(path)
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        with os.fdopen(fd, "wb") as fh:
            os.fchmod(fh.fileno(), 0o666 & ~_umask())
            fh.write(data)
        os.replace(tmp, path)
    except OSError as exc:
        if tmp and os.path.exists(tmp):
            os.unlink(tmp)
        raise OutputError(f"cannot write {path}: {exc.strerror or exc}") from None
    except BaseException:
        if tmp and os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def figure_png(fig: Any, dpi: float) -> bytes:
    """Return a matplotlib figure as PNG bytes, and close it."""
    buf = _io.BytesIO()
    # zlib level 1: a tenth larger than the default 6, its encoding a fraction of the time
    fig.savefig(buf, format="png", dpi=dpi, pil_kwargs={"compress_level": 1})
    plt = sys.modules.get("matplotlib.pyplot")
    if plt is not None:  # a pyplot figure is released; one made without pyplot has no manager
        plt.close(fig)
    return buf.getvalue()


def write_figure(path: str | Path, fig: Any, dpi: float) -> Path:
    """Write a matplotlib figure to ``path`` as PNG, atomically, and close it."""
    return write_bytes(path, figure_png(fig, dpi))


def write_text(path: str | Path, text: str) -> Path:
    return write_bytes(path, text.encode("utf-8"))


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else None if math.isnan(v) else ("inf" if v > 0 else "-inf")
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def write_json(path: str | Path, data: Any) -> Path:
    """Write ``data`` as indented JSON (numpy values converted, non-finite numbers as text)."""
    return write_text(path, json.dumps(_plain(data), indent=2) + "\n")


def _cell(v: Any) -> Any:
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    return v


def read_summary(path: str | Path, missing_ok: bool = True) -> dict[str, Any]:
    """Return the mapping in a ``summary.json`` ({} when absent and ``missing_ok``).

    A file that is not JSON, or not a mapping, is an InputError naming it.
    """
    path = Path(path)
    if not path.exists():
        if missing_ok:
            return {}
        raise InputError(f"{path}: no such file (expected the summary.json of a solve)")
    raw = read_regular(path, MAX_JSON_BYTES, "a summary.json")
    try:
        data = json.loads(raw.decode("utf-8-sig"))
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise InputError(f"{path}: not a readable summary.json ({exc})") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: expected a summary.json holding a mapping, found a "
                         f"{'list' if isinstance(data, list) else 'value'}")
    return data


def write_csv(path: str | Path, header: Sequence[str], rows: Iterable[Sequence[Any]]) -> Path:
    """Write a CSV with full float precision (``repr``), atomically."""
    buf = _io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in rows:
        w.writerow([_cell(v) for v in row])
    return write_text(path, buf.getvalue())


@dataclass
class TableCSV:
    """A CSV read back: the header and one numpy column or list of strings per name."""

    header: list[str]
    columns: dict[str, Any]

    def __len__(self) -> int:
        return len(next(iter(self.columns.values()))) if self.columns else 0


def read_csv(path: str | Path, text_columns: Sequence[str] = ("mode", "point")) -> TableCSV:
    """Read a CSV written by :func:`write_csv`; columns are floats except ``text_columns``."""
    raw = read_regular(path, MAX_CSV_BYTES, "a CSV file")
    try:
        text = raw.decode("utf-8-sig")  # a byte-order mark (spreadsheets write one) is not a column
    except UnicodeDecodeError:
        raise InputError(f"{path}: expected UTF-8 text, found undecodable bytes") from None
    try:
        reader = csv.reader(_io.StringIO(text, newline=""))
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise InputError(f"{path}: empty CSV file") from None
        rows = [r for r in reader if r]
    except csv.Error as exc:
        raise InputError(f"{path}: not a readable CSV file ({exc})") from None
    cols: dict[str, Any] = {}
    for j, name in enumerate(header):
        values = [r[j] if j < len(r) else "" for r in rows]
        if name in text_columns:
            cols[name] = values
        else:
            try:
                cols[name] = np.array([float(v) if v.strip() != "" else np.nan for v in values])
            except (ValueError, OverflowError):
                raise InputError(f"{path}: column {name!r} holds a value that is not a number") from None
    return TableCSV(header, cols)


#: output directories whose lock this process holds: resolved path -> open lock file
_HELD: dict[str, Any] = {}


def _acquire(directory: Path) -> None:
    """Take the directory's lock (re-entrant in one process); a second process is refused."""
    key = str(directory.resolve())
    if key in _HELD:
        return
    import fcntl  # POSIX; imported here so that reading files works everywhere

    try:
        fh = open(directory / LOCK, "a+")  # noqa: SIM115 - held until release()
    except OSError as exc:
        raise OutputError(f"cannot write into the output directory {directory}: "
                          f"{exc.strerror or exc}") from None
    try:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as exc:
        fh.seek(0)
        who = fh.read().strip()
        fh.close()
        if exc.errno in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
            raise OutputError(f"{directory}: another hybridopt run{f' (pid {who})' if who.isdigit() else ''} "
                              "is writing into this directory; wait for it to finish or choose "
                              "another --out directory") from None
        raise OutputError(f"cannot lock the output directory {directory}: {exc.strerror}") from None
    fh.seek(0)
    fh.truncate()
    fh.write(str(os.getpid()))
    fh.flush()
    _HELD[key] = fh


def _release(directory: Path) -> None:
    fh = _HELD.pop(str(directory.resolve()), None)
    if fh is not None:
        fh.close()  # closing drops the flock


class OutputDir:
    """Guard an output directory: refuse to overwrite files hybridopt did not write there.

    ``check`` (before the solve) refuses foreign files, creates the directory and takes its lock;
    ``begin`` journals the files about to be written; ``commit`` marks them complete and releases.
    """

    def __init__(self, path: str | Path, force: bool = False):
        self.path = Path(path)
        self.force = force

    def _manifest(self) -> dict[str, Any]:
        """Return the manifest ({} when absent); a ``.hybridopt.json`` not ours is refused."""
        path = self.path / MANIFEST
        if not path.exists() and not path.is_symlink():
            return {}
        try:
            data = json.loads(read_regular(path, MAX_JSON_BYTES, "a manifest").decode("utf-8"))
            if isinstance(data, dict) and data.get("written_by") == "hybridopt":
                return data
        except (InputError, UnicodeDecodeError, ValueError, RecursionError):
            pass
        if self.force:
            return {}
        raise OutputError(f"{path} exists and was not written by hybridopt; choose another --out "
                          "directory or pass --force")

    def _owned(self) -> set[str]:
        m = self._manifest()
        return {str(n) for n in [*m.get("files", []), *m.get("pending", [])] if isinstance(n, str)}

    def check(self, names: Iterable[str]) -> None:
        """Raise :class:`OutputError` if a file to be written exists and is not ours; take the lock."""
        names = list(names)
        try:
            exists = self.path.exists()
        except OSError as exc:  # a name too long, a loop of links
            raise OutputError(f"cannot use the output directory {self.path}: {exc.strerror or exc}") from None
        if exists and not self.path.is_dir():
            raise OutputError(f"output path {self.path} exists and is not a directory")
        if exists:
            owned = self._owned()
            foreign = [n for n in names if (self.path / n).exists() and n not in owned]
            if foreign and not self.force:
                raise OutputError(
                    f"{self.path}: would overwrite {', '.join(foreign)}, which hybridopt did not write "
                    f"(no entry in {MANIFEST}); choose another --out directory or pass --force")
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"cannot create the output directory {self.path}: "
                              f"{exc.strerror or exc}") from None
        _acquire(self.path)

    def begin(self, names: Iterable[str], replace: bool = True) -> None:
        """Journal the files about to be written (``replace``: the previous run's files go first)."""
        names = sorted(set(names))
        self.check(names)
        m = self._manifest()
        old = self._owned()
        keep = [] if replace else [n for n in m.get("files", []) if isinstance(n, str)]
        self._run = f"{os.getpid()}-{time.time_ns()}"
        write_json(self.path / MANIFEST, {"written_by": "hybridopt", "state": "writing", "run": self._run,
                                          "files": keep, "pending": sorted(old | set(names))})
        if replace:
            for n in old:  # ours, from an earlier run: never left beside this run's files
                f = self.path / n
                if n not in (MANIFEST, LOCK) and "/" not in n and (f.is_file() or f.is_symlink()):
                    f.unlink()

    def commit(self, written: Iterable[Path]) -> None:
        """Mark the journaled run complete with ``written`` (plus kept files); release the lock."""
        m = self._manifest()
        files = set(m.get("files", [])) | {Path(p).name for p in written}
        write_json(self.path / MANIFEST, {"written_by": "hybridopt", "state": "complete",
                                          "run": m.get("run", getattr(self, "_run", "")),
                                          "files": sorted(files)})
        self.release()

    def record(self, written: Iterable[Path]) -> None:
        """Add ``written`` to the directory's manifest (a run that was not journaled)."""
        self.check([])
        owned = self._owned() | {Path(p).name for p in written}
        write_json(self.path / MANIFEST, {"written_by": "hybridopt", "state": "complete",
                                          "files": sorted(owned)})
        self.release()

    def release(self) -> None:
        """Release the directory's lock (no-op when not held)."""
        _release(self.path)

    def state(self) -> str:
        """Return ``complete``, ``writing`` (a run was interrupted) or ``none`` (no manifest)."""
        try:
            m = self._manifest()
        except OutputError:
            return "none"
        return str(m.get("state", "complete")) if m else "none"
