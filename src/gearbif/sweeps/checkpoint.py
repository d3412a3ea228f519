"""Sweep checkpoints: a JSON-lines file of finished points, resumable bit for bit.

Layout (UTF-8, one JSON object per line)::

    {"format": "gearbif.sweep-checkpoint", "format_version": 1, "sweep": {<header>}}
    {<point record>}            # see gearbif.sweeps.result.point_record
    {<point record>}
    ...

The header (:meth:`SweepSpec.header`) holds the case TOML, grid, fixed
parameter, direction, options, coordinate, Poincare spacing and gearbif
version; resuming requires all of them to be equal. Each record carries its
``direction`` and ``index`` (position in that branch's visit order) and the
exact end state, written with Python's shortest round-trip float repr, so
continuing from it reproduces the uninterrupted sweep exactly. Records are
appended and fsync'ed one at a time; an incomplete last line (the process was
killed while writing) is discarded on resume.
"""

from __future__ import annotations

import json
import os

from ..model.case import CaseError
from .fields import FieldError, integer, mapping, string

FORMAT = "gearbif.sweep-checkpoint"
FORMAT_VERSION = 1


def _first_difference(a: dict, b: dict, prefix: str = "") -> str | None:
    for key in sorted(set(a) | set(b)):
        x, y = a.get(key, "<missing>"), b.get(key, "<missing>")
        if isinstance(x, dict) and isinstance(y, dict):
            sub = _first_difference(x, y, f"{prefix}{key}.")
            if sub:
                return sub
        elif x != y:
            if key in ("case_toml", "values"):
                return f"{prefix}{key} differs"
            return f"{prefix}{key} is {y!r} in the file, {x!r} now"
    return None


class SweepCheckpoint:
    """An open checkpoint file (use :meth:`open`)."""

    def __init__(self, path: str, header: dict, records: list[dict], handle):
        self.path = path
        self.header = header
        self._records = records
        self._handle = handle

    @classmethod
    def open(cls, path, header: dict) -> "SweepCheckpoint":
        """Open ``path`` for appending: create it, or read and check an existing one."""
        path = os.fspath(path)
        if not path.strip():
            raise CaseError(f"checkpoint: needs a file name, got {path!r}")
        if os.path.exists(path) and not os.path.isfile(path):
            kind = "a directory" if os.path.isdir(path) else "not a regular file"
            raise CaseError(f"checkpoint {path}: is {kind}, not a file")
        records: list[dict] = []
        good_bytes = 0
        if os.path.exists(path) and os.path.getsize(path) > 0:
            with open(path, "rb") as fh:
                raw = fh.read()
            lines = raw.split(b"\n")
            try:
                head = json.loads(lines[0])
            except (json.JSONDecodeError, UnicodeDecodeError):
                raise CaseError(f"checkpoint {path}: not a gearbif sweep checkpoint "
                                f"(first line is not JSON)") from None
            except RecursionError:
                raise CaseError(f"checkpoint {path}: not a gearbif sweep checkpoint "
                                f"(first line nested too deep)") from None
            if not isinstance(head, dict) or head.get("format") != FORMAT:
                raise CaseError(f"checkpoint {path}: not a gearbif sweep checkpoint")
            if head.get("format_version") != FORMAT_VERSION:
                raise CaseError(f"checkpoint {path}: format version {head.get('format_version')!r}, "
                                f"this gearbif reads {FORMAT_VERSION}")
            diff = _first_difference(header, head.get("sweep", {}))
            if diff:
                raise CaseError(f"checkpoint {path}: written for a different sweep ({diff}); "
                                f"use another checkpoint file or delete this one")
            good_bytes = len(lines[0]) + 1
            for number, line in enumerate(lines[1:], start=2):
                if not line.strip():
                    good_bytes += len(line) + 1
                    continue
                try:
                    rec = json.loads(line)
                except (json.JSONDecodeError, UnicodeDecodeError, RecursionError):
                    break  # a torn last write: drop it and everything after
                try:
                    mapping(rec, "(the record)")
                    string(rec.get("direction"), "direction", choices=("up", "down"))
                    integer(rec.get("index"), "index", minimum=0)
                except FieldError as exc:
                    raise CaseError(f"checkpoint {path}: line {number} is damaged: "
                                    f"{exc}; delete the checkpoint to start the sweep over") from None
                records.append(rec)
                good_bytes += len(line) + 1
            good_bytes = min(good_bytes, len(raw))
            handle = open(path, "r+b")
            handle.truncate(good_bytes)
            handle.seek(good_bytes)
            if good_bytes and not raw[:good_bytes].endswith(b"\n"):
                handle.write(b"\n")
        else:
            folder = os.path.dirname(os.path.abspath(path))
            os.makedirs(folder, exist_ok=True)
            handle = open(path, "wb")
            first = {"format": FORMAT, "format_version": FORMAT_VERSION, "sweep": header}
            handle.write(json.dumps(first).encode() + b"\n")
        ckpt = cls(path, header, records, handle)
        ckpt._sync()
        return ckpt

    def records(self, direction: str, n_points: int) -> list[dict]:
        """Stored records of one direction, in index order (a contiguous prefix)."""
        recs = {}
        for r in self._records:
            if r.get("direction") == direction:
                recs[int(r["index"])] = r
        out = []
        for i in range(n_points):
            if i not in recs:
                break
            out.append(recs[i])
        return out

    def append(self, record: dict) -> None:
        """Write one finished point and force it to disk."""
        self._handle.write(json.dumps(record).encode() + b"\n")
        self._records.append(record)
        self._sync()

    def _sync(self) -> None:
        self._handle.flush()
        os.fsync(self._handle.fileno())

    def close(self) -> None:
        if self._handle is not None and not self._handle.closed:
            self._handle.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
