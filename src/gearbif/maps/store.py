"""On-disk store of a stability map: a manifest and one small JSON file per finished point.

Layout (see docs/MAP_STORE.md)::

    DIR/manifest.json                 what the map is: case, grid, options, provenance
    DIR/points/t0003_up_f0017.json    one finished point (torque 3, up sweep, frequency 17)
    DIR/lock                          held (flock) by the run writing the store

Crash safety
------------
Every file is written by :func:`atomic_write_bytes`: the bytes go to a temporary
file in the same directory, which is flushed and fsync'ed, then renamed over
the final name with ``os.replace`` (atomic on POSIX and Windows), and the
directory is fsync'ed so that the rename itself is durable. A crash at any
moment leaves either no final file or the complete one; at worst a stray
``.*.tmp`` file, which loading ignores (and opening a store for writing
deletes). Points are written only by the main process of a run, never by
workers, and a finished point is never overwritten.
"""

from __future__ import annotations

import datetime
import json
import os
import re
import sys
import tempfile
from pathlib import Path

from .._version import __version__
from ..model.case import CaseError
from ..sweeps.fields import FieldError, check_finite_everywhere, mapping, required, string
from .point_file import DIRECTIONS, check_point_record

STORE_FORMAT = "gearbif-map-store"
STORE_FORMAT_VERSION = 2
"""Version 2: every point holds the regime verdict of the pipeline and the options are the
verdict's budgets. Version 1 stores (the old classifier's labels) are refused, not converted."""
MANIFEST = "manifest.json"
POINTS = "points"
LOCK = "lock"
POINT_RE = re.compile(r"^t(\d{4,})_(up|down)_f(\d{4,})\.json$")
IDENTITY_KEYS = ("format", "format_version", "case_toml", "grid", "options")
"""Manifest entries that must match to resume a store (the rest is provenance)."""


def _file_mode() -> int:
    """Permissions of a new file under the current umask (mkstemp's own are 0600)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


_FILE_MODE = _file_mode()


class StoreError(CaseError):
    """A map store cannot be used as asked (one-line message naming the store)."""


def point_filename(torque_index: int, direction: str, frequency_index: int) -> str:
    """``t{ti:04d}_{direction}_f{fi:04d}.json``."""
    if direction not in DIRECTIONS:
        raise ValueError(f"direction must be 'up' or 'down', got {direction!r}")
    return f"t{int(torque_index):04d}_{direction}_f{int(frequency_index):04d}.json"


# --------------------------------------------------------------------------- atomic writes
def fsync_directory(path: str | os.PathLike) -> None:
    """Make a rename or creation in ``path`` durable (no-op where directories cannot be opened)."""
    try:
        fd = os.open(os.fspath(path), os.O_RDONLY)
    except OSError:  # e.g. Windows
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` so that a crash leaves the old state or the whole new file.

    Temporary file ``.NAME.XXXX.tmp`` in the same directory, write, flush,
    fsync, ``os.replace`` onto ``path``, fsync the directory. On any error the
    temporary file is removed and the error re-raised.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        if hasattr(os, "fchmod"):
            os.fchmod(fd, _FILE_MODE)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    fsync_directory(path.parent)
    return path


def dumps_json(obj) -> bytes:
    """Canonical JSON bytes (sorted keys, no NaN, trailing newline)."""
    return (json.dumps(obj, sort_keys=True, indent=1, allow_nan=False) + "\n").encode("utf-8")


def atomic_write_json(path: str | os.PathLike, obj) -> Path:
    return atomic_write_bytes(path, dumps_json(obj))


# --------------------------------------------------------------------------- manifest
def new_manifest(case_toml: str, grid: dict, options: dict, command_line=None) -> dict:
    """The manifest of a new map (identity entries plus provenance)."""
    return {
        "format": STORE_FORMAT, "format_version": STORE_FORMAT_VERSION,
        "case_toml": case_toml, "grid": grid, "options": options,
        "gearbif_version": __version__,
        "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "command_line": list(sys.argv if command_line is None else command_line),
        "point_files": "points/t{torque_index:04d}_{direction}_f{frequency_index:04d}.json",
    }


def read_manifest(out_dir: str | os.PathLike) -> dict:
    """The manifest of the store in ``out_dir`` (StoreError if there is none or it is unreadable)."""
    path = Path(out_dir) / MANIFEST
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise StoreError(f"store '{out_dir}': no map here ({MANIFEST} not found)") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise StoreError(f"store '{out_dir}': {MANIFEST} is unreadable ({type(exc).__name__}: "
                         f"{str(exc)[:120]})") from None
    if not isinstance(data, dict) or data.get("format") != STORE_FORMAT:
        raise StoreError(f"store '{out_dir}': {MANIFEST} is not a gearbif map store")
    version = data.get("format_version")
    if version == 1:
        raise StoreError(f"store '{out_dir}': written by an earlier gearbif (map store format "
                         f"version 1, regimes without the verdict pipeline); this gearbif reads "
                         f"version {STORE_FORMAT_VERSION}: compute the map again into a new --out")
    if version != STORE_FORMAT_VERSION:
        raise StoreError(f"store '{out_dir}': format version {version!r} is not "
                         f"supported (this gearbif reads version {STORE_FORMAT_VERSION})")
    try:
        check_finite_everywhere(data)
        string(required(data, "case_toml"), "case_toml")
        mapping(required(data, "grid"), "grid")
        mapping(required(data, "options"), "options")
    except FieldError as exc:
        raise StoreError(f"store '{out_dir}': {MANIFEST} is damaged: {exc}") from None
    return data


def _identity(manifest: dict) -> dict:
    out = {k: manifest.get(k) for k in IDENTITY_KEYS}
    grid = out["grid"] or {}
    out["grid"] = {k: grid.get(k) for k in ("mesh_frequency_hz", "torque")}
    return out


def manifest_difference(stored: dict, wanted: dict) -> str | None:
    """Which identity entry differs (``"grid (torque)"``, ``"case"``, ...), or None if identical."""
    a, b = _identity(json.loads(dumps_json(stored))), _identity(json.loads(dumps_json(wanted)))
    for key in IDENTITY_KEYS:
        if a[key] != b[key]:
            if key == "case_toml":
                return "case"
            if isinstance(a[key], dict) and isinstance(b[key], dict):
                keys = sorted(k for k in set(a[key]) | set(b[key]) if a[key].get(k) != b[key].get(k))
                return f"{key} ({', '.join(keys)})"
            return key
    return None


# --------------------------------------------------------------------------- store
def _lock(path: Path):
    """An exclusive advisory lock on ``path`` (None where fcntl does not exist)."""
    try:
        import fcntl
    except ImportError:  # Windows: no lock
        return None
    fh = open(path, "a+b")
    try:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        fh.close()
        return False
    return fh


class MapStore:
    """A map store opened for writing by one run (hold it with ``with``).

    Use :meth:`open`; :meth:`load_points` returns the finished points and
    :meth:`write_point` adds one, atomically and never over an existing point.
    """

    def __init__(self, path: Path, manifest: dict, lock_handle=None):
        self.path = Path(path)
        self.manifest = manifest
        self._lock = lock_handle

    @property
    def points_dir(self) -> Path:
        return self.path / POINTS

    @classmethod
    def open(cls, out_dir: str | os.PathLike, manifest: dict, resume: bool = False) -> "MapStore":
        """Create the store or, with ``resume``, reopen it if its manifest is identical.

        Refused (StoreError, one line): an existing map without ``resume``; a
        map with a different case/grid/options; a non-empty directory that is
        not a map store; a store in use by another run.
        """
        path = Path(out_dir)
        if path.exists() and not path.is_dir():
            raise StoreError(f"store '{out_dir}': exists and is not a directory")
        exists = (path / MANIFEST).exists()
        if exists:
            stored = read_manifest(path)
            diff = manifest_difference(stored, manifest)
            if diff is not None:
                raise StoreError(f"store '{out_dir}': the stored map differs in {diff}; "
                                 f"use another --out (or --resume without CASE to continue it)")
            if not resume:
                raise StoreError(f"store '{out_dir}': already holds a map; use --resume to "
                                 f"continue it or another --out")
        elif path.is_dir() and any(p.name != LOCK for p in path.iterdir()):
            raise StoreError(f"store '{out_dir}': directory is not empty and holds no map "
                             f"({MANIFEST} not found); use an empty or new directory")
        path.mkdir(parents=True, exist_ok=True)
        lock = _lock(path / LOCK)
        if lock is False:
            raise StoreError(f"store '{out_dir}': in use by another running 'gearbif map'")
        try:
            if not exists:
                (path / POINTS).mkdir(exist_ok=True)
                fsync_directory(path)
                atomic_write_json(path / MANIFEST, manifest)
                store_manifest = manifest
            else:
                store_manifest = stored
                if (path / POINTS).exists() and not (path / POINTS).is_dir():
                    raise StoreError(f"store '{out_dir}': {POINTS} is not a directory")
                (path / POINTS).mkdir(exist_ok=True)
            store = cls(path, store_manifest, lock)
            store.remove_temporary_files()
        except BaseException:
            if lock:
                lock.close()
            raise
        return store

    def remove_temporary_files(self) -> int:
        """Delete stray ``.*.tmp`` files of interrupted writes (only while holding the lock)."""
        n = 0
        for directory in (self.path, self.points_dir):
            for p in directory.glob(".*.tmp"):
                try:
                    p.unlink()
                    n += 1
                except OSError:
                    pass
        return n

    def load_points(self, n_free: int | None = None, mesh_names=None) -> dict:
        return load_points(self.path, n_free, mesh_names)

    def write_point(self, record: dict) -> Path:
        """Write one finished point atomically; refuses to overwrite a finished point."""
        path = self.points_dir / point_filename(record["torque_index"], record["direction"],
                                                record["frequency_index"])
        if path.exists() and not path.is_file():
            raise _damaged(self.path, path.name, "is not a regular file")
        if path.exists():
            raise StoreError(f"store '{self.path}': point {path.name} is already finished "
                             f"(a finished point is never recomputed)")
        return atomic_write_json(path, record)

    def close(self) -> None:
        if self._lock:
            self._lock.close()
            self._lock = None

    def __enter__(self) -> "MapStore":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def load_points(out_dir: str | os.PathLike, n_free: int | None = None, mesh_names=None) -> dict:
    """Finished points of a store: ``{(torque_index, direction, frequency_index): record}``.

    Only names like :func:`point_filename` count; temporary files of
    interrupted writes and anything else are ignored. A point file that
    cannot be read, is not a regular file, or has a field of the wrong type or
    value (which atomic writing rules out, so only outside damage) is a
    StoreError naming the file and the field (see
    :func:`gearbif.maps.point_file.check_point_record`; ``n_free`` and
    ``mesh_names`` of the store's case check the final state and the meshes).
    """
    pdir = Path(out_dir) / POINTS
    out = {}
    if not pdir.is_dir():
        return out
    for p in sorted(pdir.iterdir()):
        m = POINT_RE.match(p.name)
        if m is None:
            continue
        key = (int(m.group(1)), m.group(2), int(m.group(3)))
        out[key] = read_point_file(p, key, out_dir, n_free, mesh_names)
    return out


def _damaged(out_dir, name: str, problem: str) -> StoreError:
    return StoreError(f"store '{out_dir}': point file {name} {problem}; delete it (and the later "
                      f"points of its sweep) to recompute that point")


def read_point_file(path: Path, key: tuple, out_dir, n_free: int | None = None,
                    mesh_names=None) -> dict:
    """One point file, checked field by field (StoreError naming the file and the field)."""
    if not path.is_file():
        kind = "a directory" if path.is_dir() else "not a regular file"
        raise _damaged(out_dir, path.name, f"is {kind}")
    try:
        rec = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise _damaged(out_dir, path.name, f"is damaged ({type(exc).__name__}: "
                                           f"{str(exc)[:120]})") from None
    try:
        check_point_record(rec, n_free, mesh_names)
    except FieldError as exc:
        raise _damaged(out_dir, path.name, f"is damaged: {exc}") from None
    if (rec["torque_index"], rec["direction"], rec["frequency_index"]) != key:
        raise _damaged(out_dir, path.name, "does not hold that point (torque_index, direction, "
                                           "frequency_index differ from the name)")
    return rec
