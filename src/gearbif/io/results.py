"""Result files: NPZ arrays plus an embedded JSON metadata record (see docs/FILE_FORMAT.md).

:func:`save_result` writes a :class:`SimulationResult` or :class:`SweepResult`
to one ``.npz`` file; :func:`load_result` reads it back to an equal object
(every array bit for bit with its dtype, every string and number exactly).
The metadata record (the ``metadata`` member, UTF-8 JSON stored as a uint8
array so that no pickle is ever needed) carries the provenance: format name
and version, the case as TOML text, the options, the gearbif version, the
creation time and the command line. :func:`summary` / :func:`save_json`
export the human-sized JSON summary instead.

All writes are atomic: the file is written to a temporary file in the target
folder, flushed and fsync'ed, then renamed over the target with
:func:`os.replace`, so a reader sees either the old or the complete new file.
"""

from __future__ import annotations

import datetime as _dt
import io
import json
import math
import os
import zipfile
import zlib
from dataclasses import fields

import numpy as np

from .._version import __version__
from ..integrate.result import (CONTACT_NAMES, ContactEvent, FailedRunError, SimulationOptions,
                                SimulationResult)
from ..model.case import Case, CaseError
from ..model.casefile import dumps_case
from ..sweeps.result import (ARRAY_FIELDS, TEXT_FIELDS, SweepBranch, SweepResult,
                             coordinate_unit)

FORMAT_VERSION = 1
SIMULATION_FORMAT = "gearbif.simulation-result"
SWEEP_FORMAT = "gearbif.sweep-result"
METADATA_KEY = "metadata"
SIMULATION_ARRAYS = ("t", "q", "v", "radii", "mesh_deflection", "mesh_force", "contact",
                     "final_q", "final_v", "final_mode")
_CONTACT_CODE = {name: code for code, name in CONTACT_NAMES.items()}


# --------------------------------------------------------------------------- atomic writes
def atomic_write(path, data: bytes) -> str:
    """Write ``data`` to ``path`` atomically (temp file in the same folder, fsync, os.replace).

    The one atomic writer is :func:`gearbif.maps.store.atomic_write_bytes`; this
    adds the one-line error for a missing folder.
    """
    from ..maps.store import atomic_write_bytes

    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise CaseError(f"{path}: folder '{folder}' does not exist")
    atomic_write_bytes(path, data)
    return path


def _case_toml(case) -> str | None:
    if case is None:
        return None
    if isinstance(case, str):
        from ..model.casefile import load_case

        case = load_case(case)
    if not isinstance(case, Case):  # a GearModel
        case = getattr(case, "case", None)
        if not isinstance(case, Case):
            raise CaseError("case: expected a Case, GearModel or case name")
    return dumps_case(case)


def _metadata(fmt: str, case_toml, command_line, result_meta: dict) -> dict:
    return {"format": fmt, "format_version": FORMAT_VERSION,
            "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "gearbif_version": __version__,
            "command_line": None if command_line is None else [str(a) for a in command_line],
            "case_toml": case_toml, "result": result_meta}


# --------------------------------------------------------------------------- simulation
def _simulation_arrays(r: SimulationResult) -> tuple[dict, dict]:
    arrays = {name: np.asarray(getattr(r, name)) for name in SIMULATION_ARRAYS}
    arrays["event_time"] = np.array([e.time for e in r.events], dtype=np.float64)
    arrays["event_mesh"] = np.array([e.mesh for e in r.events], dtype=np.int64)
    arrays["event_before"] = np.array([_CONTACT_CODE[e.before] for e in r.events], dtype=np.int8)
    arrays["event_after"] = np.array([_CONTACT_CODE[e.after] for e in r.events], dtype=np.int8)
    meta = {"case_name": r.case_name, "mesh_frequency_hz": float(r.mesh_frequency_hz),
            "torque": float(r.torque), "options": r.options.to_dict(),
            "dof_names": list(r.dof_names), "mesh_names": list(r.mesh_names),
            "status": r.status, "computed_samples": int(r.computed_samples),
            "counters": dict(r.counters)}
    return arrays, meta


def _simulation_from(arrays, meta) -> SimulationResult:
    names = tuple(meta["mesh_names"])
    events = tuple(
        ContactEvent(float(t), int(m), names[int(m)], CONTACT_NAMES[int(b)], CONTACT_NAMES[int(a)])
        for t, m, b, a in zip(arrays["event_time"], arrays["event_mesh"],
                              arrays["event_before"], arrays["event_after"]))
    return SimulationResult(
        case_name=meta["case_name"], mesh_frequency_hz=meta["mesh_frequency_hz"],
        torque=meta["torque"], options=SimulationOptions(**meta["options"]),
        dof_names=tuple(meta["dof_names"]), mesh_names=names, events=events,
        status=meta["status"], counters=dict(meta["counters"]),
        computed_samples=_computed_samples(meta, arrays["t"].shape[0]),
        **{name: arrays[name] for name in SIMULATION_ARRAYS})


def _computed_samples(meta, k: int) -> int:
    """``computed_samples`` of a stored simulation (files before it: all if ok, else none)."""
    if "computed_samples" in meta:
        return int(meta["computed_samples"])
    return k if meta["status"] == "ok" else 0


# --------------------------------------------------------------------------- sweep
def _sweep_arrays(r: SweepResult) -> tuple[dict, dict]:
    arrays = {"values": np.asarray(r.values)}
    text = {}
    for b in r.branches:
        for name in ARRAY_FIELDS:
            arrays[f"{b.direction}.{name}"] = np.asarray(getattr(b, name))
        text[b.direction] = {name: list(getattr(b, name)) for name in TEXT_FIELDS}
    meta = {"parameter": r.parameter, "coordinate": r.coordinate,
            "poincare_every": r.poincare_every, "directions": list(r.directions),
            "case_name": r.case_name, "options": r.options.to_dict(),
            "mesh_names": list(r.mesh_names), "dof_names": list(r.dof_names),
            "computed_by": r.gearbif_version, "status": r.status,
            "counters": dict(r.counters), "branch_text": text}
    if r.verdict_options is not None:   # a sweep with a verdict at every point
        meta["verdict_options"] = r.verdict_options.to_dict()
        meta["verdicts"] = {b.direction: list(b.verdicts or ()) for b in r.branches}
    return arrays, meta


def _sweep_from(arrays, meta, case_toml) -> SweepResult:
    from ..sweeps import fields as F
    from ..sweeps.verdicts import check_verdict, check_verdict_options

    vopts = None
    if meta.get("verdict_options") is not None:
        try:
            vopts = check_verdict_options(meta["verdict_options"], "verdict_options")
            for d, vs in F.mapping(F.required(meta, "verdicts"), "verdicts").items():
                for i, v in enumerate(F.sequence(vs, f"verdicts.{d}")):
                    check_verdict(v, f"verdicts.{d}[{i}]")
        except F.FieldError as exc:
            raise CaseError(f"metadata: {exc}") from None
    branches = []
    for d in meta["directions"]:
        values = {name: arrays[f"{d}.{name}"] for name in ARRAY_FIELDS}
        values.update({name: tuple(meta["branch_text"][d][name]) for name in TEXT_FIELDS})
        if vopts is not None:
            values["verdicts"] = tuple(meta["verdicts"].get(d, ()))
        branches.append(SweepBranch(direction=d, **values))
    return SweepResult(parameter=meta["parameter"], values=arrays["values"],
                       coordinate=meta["coordinate"], poincare_every=meta["poincare_every"],
                       branches=tuple(branches), case_name=meta["case_name"],
                       case_toml=case_toml, options=SimulationOptions(**meta["options"]),
                       mesh_names=tuple(meta["mesh_names"]), dof_names=tuple(meta["dof_names"]),
                       gearbif_version=meta["computed_by"], status=meta["status"],
                       counters=dict(meta["counters"]), verdict_options=vopts)


# --------------------------------------------------------------------------- public API
def save_result(result, path, *, case=None, command_line=None, allow_failed: bool = False) -> str:
    """Write a SimulationResult or SweepResult to an NPZ file (atomically).

    Parameters
    ----------
    result : SimulationResult or SweepResult
    path : path of the file (``.npz`` recommended; written as given).
    case : Case, GearModel or name, optional
        The case of a SimulationResult, stored as TOML (a SweepResult carries
        its own). Its name must match ``result.case_name``.
    command_line : list of str, optional
        The command that produced the result (provenance).
    allow_failed : bool
        A failed SimulationResult is refused (:class:`FailedRunError`, one
        line naming its status, nothing written) unless this is True; it is
        then stored with its status and ``computed_samples`` (the samples it
        did not compute are NaN). A SweepResult records each failed point as
        failed and is always written.

    Returns
    -------
    str : the path written.
    """
    if isinstance(result, SimulationResult) and not result.success and not allow_failed:
        raise FailedRunError(f"save: the simulation failed: {result.status}; nothing written "
                             f"(allow_failed=True stores it with its status)")
    if isinstance(result, SweepResult):
        arrays, meta = _sweep_arrays(result)
        fmt, toml = SWEEP_FORMAT, result.case_toml
        if case is not None and _case_toml(case) != toml:
            raise CaseError("case: differs from the case the sweep was computed for")
    elif isinstance(result, SimulationResult):
        arrays, meta = _simulation_arrays(result)
        fmt, toml = SIMULATION_FORMAT, _case_toml(case)
        if case is not None:
            from ..model.casefile import loads_case

            name = loads_case(toml).name
            if name != result.case_name:
                raise CaseError(f"case: '{name}' is not the case of the result ('{result.case_name}')")
    else:
        raise CaseError(f"result: cannot save a {type(result).__name__}")
    record = _metadata(fmt, toml, command_line, meta)
    text = json.dumps(record, allow_nan=True).encode("utf-8")
    arrays[METADATA_KEY] = np.frombuffer(text, dtype=np.uint8)
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return atomic_write(path, buf.getvalue())


def read_metadata(path) -> dict:
    """The metadata record of a result file (format, provenance, case TOML, ...)."""
    with _open_npz(path) as z:
        return _read_meta(z, path)


_READ_ERRORS = (KeyError, TypeError, ValueError, IndexError, AttributeError, EOFError, OSError,
                zipfile.BadZipFile, zlib.error, RecursionError)
"""What reading a damaged or foreign NPZ file can raise (json and Unicode errors are ValueErrors)."""


def _damaged(path, exc) -> CaseError:
    text = " ".join(str(exc).split())[:160]
    return CaseError(f"result file '{path}': not an NPZ result file or damaged "
                     f"({type(exc).__name__}: {text})")


def _open_npz(path):
    path = os.fspath(path)
    if not path.strip():
        raise CaseError(f"result file {path!r}: needs a file name")
    if os.path.isdir(path):
        raise CaseError(f"result file '{path}': is a directory")
    try:
        z = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise CaseError(f"result file '{path}': not found") from None
    except _READ_ERRORS as exc:
        raise _damaged(path, exc) from None
    if not isinstance(z, np.lib.npyio.NpzFile):
        raise CaseError(f"result file '{path}': a single .npy array, not an NPZ result file")
    return z


def _read_meta(z, path) -> dict:
    if METADATA_KEY not in z.files:
        raise CaseError(f"result file '{path}': no gearbif metadata record")
    try:
        meta = json.loads(z[METADATA_KEY].tobytes().decode("utf-8"))
    except _READ_ERRORS as exc:
        raise _damaged(path, exc) from None
    if not isinstance(meta, dict):
        raise CaseError(f"result file '{path}': the metadata record is not a JSON object")
    if meta.get("format") not in (SIMULATION_FORMAT, SWEEP_FORMAT):
        raise CaseError(f"result file '{path}': unknown format {meta.get('format')!r}")
    if meta.get("format_version") != FORMAT_VERSION:
        raise CaseError(f"result file '{path}': format version {meta.get('format_version')!r}, "
                        f"this gearbif reads {FORMAT_VERSION}")
    if not isinstance(meta.get("result"), dict):
        raise CaseError(f"result file '{path}': the metadata record has no result entry")
    return meta


def _shape(arrays: dict, name: str, shape: tuple) -> None:
    a = arrays[name]
    if a.shape != shape:
        raise CaseError(f"array '{name}' has shape {a.shape}, expected {shape}")


def _check_simulation(r: SimulationResult, arrays: dict) -> None:
    """Array shapes agree with each other and with the names (one line naming the array)."""
    k, n, nm = len(r.t), len(r.dof_names), len(r.mesh_names)
    for name, shape in (("t", (k,)), ("q", (k, n)), ("v", (k, n)), ("radii", (n,)),
                        ("mesh_deflection", (k, nm)), ("mesh_force", (k, nm)),
                        ("contact", (k, nm)), ("final_q", (n,)), ("final_v", (n,))):
        _shape(arrays, name, shape)
    ne = len(arrays["event_time"])
    for name in ("event_mesh", "event_before", "event_after"):
        _shape(arrays, name, (ne,))


def _check_sweep(r: SweepResult, arrays: dict) -> None:
    nv, n, nm = len(r.values), len(r.dof_names), len(r.mesh_names)
    _shape(arrays, "values", (nv,))
    per_mesh, per_dof = ("separated_fraction", "back_fraction"), ("final_q", "final_v")
    for b in r.branches:
        k = len(b.rms)
        if k > nv or len(b.status) != k or len(b.start) != k:
            raise CaseError(f"branch '{b.direction}' has {k} points, {len(b.status)} statuses "
                            f"and {len(b.start)} starts for {nv} grid values")
        if b.verdicts is not None and len(b.verdicts) != k:
            raise CaseError(f"branch '{b.direction}' has {k} points and {len(b.verdicts)} verdicts")
        for name in ARRAY_FIELDS:
            a = arrays[f"{b.direction}.{name}"]
            want = ((k, nm) if name in per_mesh else (k, n) if name in per_dof
                    else (k,) + a.shape[1:] if name.startswith("poincare") else (k,))
            _shape(arrays, f"{b.direction}.{name}", want)


def load_result(path):
    """Read a file written by :func:`save_result`: a SimulationResult or SweepResult.

    A damaged, truncated or foreign file is refused with one line naming it
    (CaseError), whatever part of it is broken.
    """
    with _open_npz(path) as z:
        meta = _read_meta(z, path)
        try:
            arrays = {name: z[name] for name in z.files if name != METADATA_KEY}
            if meta["format"] == SIMULATION_FORMAT:
                result = _simulation_from(arrays, meta["result"])
                _check_simulation(result, arrays)
            else:
                result = _sweep_from(arrays, meta["result"], meta["case_toml"])
                _check_sweep(result, arrays)
        except CaseError as exc:
            raise CaseError(f"result file '{path}': {exc}") from None
        except _READ_ERRORS as exc:
            raise _damaged(path, exc) from None
    return result


def _json_number(x):
    x = float(x)
    return x if math.isfinite(x) else None


def simulation_summary(result: SimulationResult, coordinate: str = "sun.u") -> dict:
    """JSON-able summary of a simulation: RMS etc. of ``coordinate`` (SI), contact, cost.

    Of a failed simulation: its ``status`` (what failed and where),
    ``computed_samples`` of ``samples``, and null for every measure.
    """
    ok = result.success
    return {"format": "gearbif.simulation-summary", "case": result.case_name,
            "mesh_frequency_hz": float(result.mesh_frequency_hz), "torque": float(result.torque),
            "coordinate": coordinate, "unit": coordinate_unit(coordinate),
            "rms": _json_number(result.rms(coordinate)) if ok else None,
            "peak_to_peak": _json_number(result.peak_to_peak(coordinate)) if ok else None,
            "mean": _json_number(np.mean(result.coordinate(coordinate))) if ok else None,
            "status": result.status, "samples": int(np.shape(result.t)[0]),
            "computed_samples": int(result.computed_samples), "counters": dict(result.counters),
            "contact_fractions": result.contact_fractions() if ok else None,
            "events": len(result.events), "options": result.options.to_dict(),
            "recorded_periods": result.options.periods, "gearbif_version": __version__}


def summary(result, coordinate: str = "sun.u") -> dict:
    """JSON summary of a SimulationResult (of ``coordinate``) or a SweepResult."""
    if isinstance(result, SweepResult):
        return result.to_dict()
    if isinstance(result, SimulationResult):
        return simulation_summary(result, coordinate)
    raise CaseError(f"result: no summary for a {type(result).__name__}")


def dumps_json(data: dict) -> str:
    """Strict JSON text (no NaN) of a summary dict, indented."""
    return json.dumps(data, indent=2, allow_nan=False) + "\n"


def save_json(result_or_summary, path, coordinate: str = "sun.u") -> str:
    """Write the JSON summary of a result (or a summary dict) atomically."""
    data = result_or_summary if isinstance(result_or_summary, dict) else summary(
        result_or_summary, coordinate)
    return atomic_write(path, dumps_json(data).encode("utf-8"))


def results_equal(a, b) -> bool:
    """Exact equality of two results (arrays bitwise with dtype, NaN equal to NaN)."""
    if type(a) is not type(b):
        return False
    for f in fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            x, y = np.asarray(x), np.asarray(y)
            if x.dtype != y.dtype or x.shape != y.shape:
                return False
            if not np.array_equal(x, y, equal_nan=x.dtype.kind in "fc"):
                return False
        elif isinstance(x, tuple) and x and hasattr(x[0], "__dataclass_fields__"):
            if len(x) != len(y) or not all(results_equal(p, r) for p, r in zip(x, y)):
                return False
        elif x != y:
            return False
    return True
