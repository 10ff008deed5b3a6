"""Files: atomic writes, CSV and JSON, reading solution CSVs back, and output-dir safety.

Every file is written to a temporary name in its directory and moved into place, so a reader
never sees half a file. An output directory keeps a manifest ``.hybridopt.json`` of the files
hybridopt wrote there; a file that exists but is not in it was written by someone else and is
not overwritten unless asked (``--force``).
"""

from __future__ import annotations

import csv
import io as _io
import json
import math
import os
import tempfile
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hybridopt.errors import InputError, OutputError

MANIFEST = ".hybridopt.json"




def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temporary file + rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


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
    if not path.is_file():
        if missing_ok:
            return {}
        raise InputError(f"{path}: no such file (expected the summary.json of a solve)")
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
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
    with open(path, newline="") as fh:
        reader = csv.reader(fh)
        try:
            header = next(reader)
        except StopIteration:
            raise InputError(f"{path}: empty CSV file") from None
        rows = [r for r in reader if r]
    cols: dict[str, Any] = {}
    for j, name in enumerate(header):
        values = [r[j] if j < len(r) else "" for r in rows]
        if name in text_columns:
            cols[name] = values
        else:
            try:
                cols[name] = np.array([float(v) if v != "" else np.nan for v in values])
            except ValueError:
                raise InputError(f"{path}: column {name!r} holds a value that is not a number") from None
    return TableCSV(header, cols)


class OutputDir:
    """Guard an output directory: refuse to overwrite files hybridopt did not write there."""

    def __init__(self, path: str | Path, force: bool = False):
        self.path = Path(path)
        self.force = force

    def _owned(self) -> set[str]:
        try:
            data = json.loads((self.path / MANIFEST).read_text())
            return set(data.get("files", []))
        except (OSError, ValueError):
            return set()

    def check(self, names: Iterable[str]) -> None:
        """Raise :class:`OutputError` if a file to be written exists and is not ours."""
        if self.path.exists() and not self.path.is_dir():
            raise OutputError(f"output path {self.path} exists and is not a directory")
        if self.force or not self.path.exists():
            return
        owned = self._owned()
        foreign = [n for n in names if (self.path / n).exists() and n not in owned]
        if foreign:
            raise OutputError(
                f"{self.path}: would overwrite {', '.join(foreign)}, which hybridopt did not write "
                f"(no entry in {MANIFEST}); choose another --out directory or pass --force")

    def record(self, written: Iterable[Path]) -> None:
        """Add ``written`` to the directory's manifest."""
        owned = self._owned() | {Path(p).name for p in written}
        write_json(self.path / MANIFEST, {"written_by": "hybridopt", "files": sorted(owned)})
