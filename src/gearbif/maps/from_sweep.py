"""Map points that a frequency sweep computes on its way (computed once, used twice).

A map chain at one torque runs, point by point, the same
:func:`~gearbif.analysis.verdict.classify_operating_point` from the previous
point's final state as a frequency sweep's branch in the same direction. When
the map's frequencies, torque and verdict options are the sweep's, its chain
*is* the sweep's branch: every verdict, and so every map point, is the same
deterministic function of the same inputs. :class:`SweepMapPoints` rides along
a sweep (it is a sweep keeper, offered every verdict point of a branch, see
:func:`gearbif.sweeps.sweep.run_branch`) and builds the map points of the
branches whose grid it was given; :func:`gearbif.maps.compute_map` takes them
(``given=``) instead of computing them again, after checking that each was
computed from exactly the state its own chain would have started it from.

Nothing is assumed: a point whose start differs (a sweep point resumed from a
checkpoint, whose verdict is not at hand, or a chain that diverged) is simply
not given, and the map computes it itself.
"""

from __future__ import annotations

import time

import numpy as np

from .point import _model, point_from_verdict

__all__ = ["SweepMapPoints", "same_start"]


def _state_dict(state):
    """``{"q": [...], "v": [...]}`` of a (q, v) start state (None: the static equilibrium)."""
    if state is None:
        return None
    q, v = state
    return {"q": np.asarray(q, dtype=float).tolist(), "v": np.asarray(v, dtype=float).tolist()}


def same_start(given, wanted) -> bool:
    """True when two start states (None or ``{"q", "v"}`` lists) are identical, bit for bit."""
    if given is None or wanted is None:
        return given is None and wanted is None
    return all(list(map(float, given[k])) == list(map(float, wanted[k])) for k in ("q", "v"))


class SweepMapPoints:
    """Map points of one torque, built from the verdicts of a sweep's branches.

    Parameters
    ----------
    case_toml : str
        The case, as the map has it (:func:`gearbif.model.casefile.dumps_case`).
    torque : float
        The map torque of the sweep [N m] (the sweep's torque).
    frequencies : sequence of float
        The map's mesh frequencies [Hz], ascending; the sweep's grid must be the
        same (the map's chain of each direction is then the sweep's branch).

    Offered a sweep point (:meth:`offer`), it keeps the map point of that
    verdict with the state the verdict started from. :attr:`points` maps
    ``(direction, frequency index)`` to ``(start state, map point)``; a branch
    run in a worker process fills a copy (:meth:`empty`) that :meth:`update`
    merges.
    """

    def __init__(self, case_toml: str, torque: float, frequencies):
        self.case_toml = case_toml
        self.torque = float(torque)
        self.frequencies = tuple(float(f) for f in frequencies)
        self.points: dict = {}

    def empty(self) -> "SweepMapPoints":
        """A keeper of the same map row with no points yet (for a worker process)."""
        return SweepMapPoints(self.case_toml, self.torque, self.frequencies)

    def offer(self, record: dict, response, verdict=None, initial_state=None) -> None:
        """Keep the map point of a sweep point's verdict if it lies on this map row.

        ``initial_state`` is the (q, v) the verdict started from (None: the static
        equilibrium).
        """
        if verdict is None or not verdict.point:
            return
        f = float(verdict.point.get("mesh_frequency_hz", np.nan))
        if float(verdict.point.get("torque", np.nan)) != self.torque or f not in self.frequencies:
            return
        index = int(record["index"])
        fi = self.frequencies.index(f)
        # the point's place in the map's chain must be its place in the branch
        if index != (fi if record["direction"] == "up" else len(self.frequencies) - 1 - fi):
            return
        started = time.perf_counter() - float(record.get("seconds") or 0.0)
        point = point_from_verdict(_model(self.case_toml), verdict, initial_state is None, started)
        point["cost"]["computed_by"] = "sweep"
        self.points[(record["direction"], fi)] = (_state_dict(initial_state), point)

    def update(self, other: "SweepMapPoints") -> None:
        """Take the points of another keeper of the same row."""
        self.points.update(other.points)

    def given(self, torque_index: int) -> dict:
        """The points as :func:`~gearbif.maps.compute_map`'s ``given``: ``(ti, d, fi)`` keys."""
        return {(int(torque_index), d, fi): v for (d, fi), v in self.points.items()}

    def __len__(self) -> int:
        return len(self.points)
