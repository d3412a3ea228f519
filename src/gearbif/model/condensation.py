"""Which coordinates a case condenses quasi-statically, and what that costs in accuracy.

``[constraints] condense_above_hz = f_c`` asks for the modes of the linearised
model (mean mesh stiffness, all meshes in contact) above f_c to be removed.
In a planetary gear these are support modes carried by one coordinate each
(the paper case: ring rotation 183 kHz, carrier rotation 53 kHz, ring
translation 24 kHz; their modal mass lies to more than 99 % in one
coordinate), so the reduction is made on those coordinates: they lose their
inertia and damping and follow the static balance of their own rows in every
contact state (:mod:`gearbif.kernels.gear_condense`). Because the kernels hold
the contact state, the mesh stiffness and the time fixed in each evaluation,
this is exact Guyan (static) condensation of the current state at every
instant, not of the mean one.

The error of the reduction is the inertia of the condensed coordinates: their
own modes respond at frequency f as 1 / (1 - (f / f_i)^2) instead of 1, and the
modes that stay shift. :func:`condense` reports that shift (the Guyan-reduced
natural frequencies against the full model's); the dynamic error on a
response is measured by ``benchmarks/bench_condensation.py`` and by
``gearbif simulate --compare-full``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from .case import CaseError
from .limits import fmt

CARRIED_FRACTION = 0.9
"""A mode above the cutoff must have this fraction of its modal mass on the
coordinates condensed for it (else the reduction would cut a mode that the
remaining coordinates carry too)."""


@dataclass(frozen=True)
class Condensation:
    """The coordinates condensed for a cutoff, and the reduction's effect on the modes.

    Attributes
    ----------
    cutoff_hz : float
    coordinates : tuple of str
        Condensed free coordinates, in model order.
    indices : tuple of int
        Their indices among the free coordinates.
    removed_hz : (nf,) natural frequency of the removed mode each condensed coordinate carries [Hz].
    full_hz : (ns,) the other natural frequencies of the full model [Hz].
    reduced_hz : (ns,) those of the condensed model [Hz] (Guyan reduction).
    """

    cutoff_hz: float
    coordinates: tuple[str, ...]
    indices: tuple[int, ...]
    removed_hz: np.ndarray
    full_hz: np.ndarray
    reduced_hz: np.ndarray

    @property
    def max_frequency_shift(self) -> float:
        """Largest relative shift of a remaining natural frequency (rigid modes excluded)."""
        keep = self.full_hz > 1e-9 * max(float(self.full_hz.max(initial=0.0)), 1.0)
        if not np.any(keep):
            return 0.0
        return float(np.max(np.abs(self.reduced_hz[keep] / self.full_hz[keep] - 1.0)))

    @property
    def fastest_hz(self) -> float:
        """Highest natural frequency left in the condensed model [Hz]."""
        return float(self.reduced_hz.max(initial=0.0))

    def summary(self) -> str:
        """One line: what was condensed and how much the remaining modes moved."""
        removed = ", ".join(f"{c} ({fmt(f)} Hz)" for c, f in zip(self.coordinates, self.removed_hz))
        return (f"condensed above {fmt(self.cutoff_hz)} Hz: {removed}; the remaining natural "
                f"frequencies shift by at most {100 * self.max_frequency_shift:.3g} % "
                f"(highest now {fmt(self.fastest_hz)} Hz)")

    def to_dict(self) -> dict:
        return {"cutoff_hz": self.cutoff_hz, "coordinates": list(self.coordinates),
                "removed_hz": [float(f) for f in self.removed_hz],
                "max_frequency_shift": self.max_frequency_shift,
                "fastest_hz": self.fastest_hz}


def condense(lin, modal, cutoff_hz: float) -> Condensation:
    """Choose the coordinates that carry the modes above ``cutoff_hz``.

    Parameters
    ----------
    lin : LinearModel
    modal : ModalResult
        Modes of ``lin`` (mass-normalised shapes on the free coordinates).
    cutoff_hz : float

    Returns
    -------
    Condensation

    Raises
    ------
    CaseError
        No mode lies above the cutoff; a mode above it is not carried by the
        coordinates chosen (less than :data:`CARRIED_FRACTION` of its modal
        mass); a condensed coordinate has no support stiffness of its own
        (its static balance would be singular when its meshes separate); or
        nothing would be left.
    """
    path = "constraints.condense_above_hz"
    freqs = np.asarray(modal.frequencies_hz, dtype=float)
    above = np.flatnonzero(freqs > cutoff_hz)
    if above.size == 0:
        raise CaseError(f"{path}: no natural frequency lies above {fmt(cutoff_hz)} Hz "
                        f"(the highest is {fmt(float(freqs.max(initial=0.0)))} Hz): nothing to "
                        f"condense; remove the key or lower it")
    if above.size >= lin.n:
        raise CaseError(f"{path}: every mode lies above {fmt(cutoff_hz)} Hz, nothing would be "
                        f"left; raise it")
    mass = np.asarray(lin.mass, dtype=float)
    phi = np.asarray(modal.shapes, dtype=float)[:, above]
    energy = mass[:, None] * phi ** 2          # columns sum to 1 (mass-normalised)
    share = energy.sum(axis=1)
    chosen = np.sort(np.argsort(-share, kind="stable")[:above.size])
    for j, f in zip(range(above.size), freqs[above]):
        carried = float(energy[chosen, j].sum())
        if carried < CARRIED_FRACTION:
            main = lin.dof_names[int(np.argmax(energy[:, j]))]
            raise CaseError(f"{path}: the mode at {fmt(float(f))} Hz is not carried by single "
                            f"coordinates (only {100 * carried:.0f} % of its modal mass on "
                            f"{', '.join(lin.dof_names[i] for i in chosen)}; most on {main}); "
                            f"choose a cutoff above it")
    kff = lin.k_bearing[np.ix_(chosen, chosen)]
    if np.any(np.linalg.eigvalsh(0.5 * (kff + kff.T)) <= 0.0):
        raise CaseError(f"{path}: {', '.join(lin.dof_names[i] for i in chosen)} have no support "
                        f"stiffness of their own (a condensed coordinate needs a bearing); "
                        f"choose a higher cutoff")
    reduced = guyan_frequencies_hz(lin, chosen)
    rest = np.setdiff1d(np.arange(freqs.size), above)
    # the removed mode of each condensed coordinate: the one whose mass it carries most of
    own = freqs[above][np.argmax(energy[chosen], axis=1)]
    return Condensation(float(cutoff_hz), tuple(lin.dof_names[i] for i in chosen),
                        tuple(int(i) for i in chosen), own, np.sort(freqs[rest]),
                        np.sort(reduced))


def guyan_frequencies_hz(lin, condensed) -> np.ndarray:
    """Natural frequencies [Hz] of the model with ``condensed`` (indices) reduced statically.

    K_red = K_ss - K_sf K_ff^-1 K_fs on the mean stiffness (all meshes in
    contact), with the masses of the kept coordinates; ascending.
    """
    chosen = np.asarray(condensed, dtype=int)
    keep = np.setdiff1d(np.arange(lin.n), chosen)
    K = 0.5 * (lin.k_mean + lin.k_mean.T)
    kss, ksf = K[np.ix_(keep, keep)], K[np.ix_(keep, chosen)]
    kred = kss - ksf @ np.linalg.solve(K[np.ix_(chosen, chosen)], ksf.T)
    lam = scipy.linalg.eigh(0.5 * (kred + kred.T), np.diag(np.asarray(lin.mass)[keep]),
                            eigvals_only=True)
    return np.sort(np.sqrt(np.clip(lam, 0.0, None)) / (2.0 * np.pi))
