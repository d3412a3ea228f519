"""The parts of a report drawn in other processes (``build_report(executor=...)``).

Each part is a function of picklable inputs that returns what the report would
have drawn itself: an example's figures, the contact, sweep and map sections
(with their JSON entries and special points, merged in the serial report's
order) and the mode shapes. :func:`job_result` takes a part's result, or None
when it failed or no worker has started it (:data:`DRAW_UNSTARTED_HERE`): the
report then draws it itself, so it is the same either way.
"""

from __future__ import annotations

from . import report_sections as rs


def part_model(case):
    """The model of a part built in another process (as _case_sections: None if it cannot assemble)."""
    from ..model.gear_model import build_model

    try:
        return None if case is None else build_model(case)
    except Exception:  # noqa: BLE001
        return None


def example_part(sim, label, case):
    """The figures of one shown example drawn in another process (:func:`example_figures`)."""
    from .report_examples import example_figures

    return example_figures(sim, label, part_model(case))


def contact_part(sweeps, branches, case):
    """The contact section built in another process: (section, its entries of the JSON)."""
    from .report_contact import contact_section

    doc: dict = {}
    return contact_section(sweeps, branches, part_model(case), doc), doc


def modes_part(case):
    """The mode-shape figure drawn in another process (as :func:`_case_sections` draws it)."""
    from ..model.gear_model import build_model

    return rs.modes_figure(build_model(case).modal, case)


def sweeps_part(sweeps, case):
    """The sweep section drawn in another process: (section, its JSON entries, its special points)."""
    from .report_sweeps import sweeps_section

    doc, special = {}, []
    return sweeps_section(sweeps, part_model(case), doc, special), doc, special


def maps_part(maps, curves):
    """The map section drawn in another process: (section, its JSON entries)."""
    from .report_maps import maps_section

    doc: dict = {}
    return maps_section(maps, doc, curves), doc


#: A part no worker has started when this process needs it is drawn here (:func:`job_result`).
DRAW_UNSTARTED_HERE = True


def job_result(job):
    """The result of an executor job; None without one, or when it failed (then drawn here).

    A job no worker has started yet is cancelled and None returned, so that this
    process draws it itself instead of waiting while the workers are busy
    (:data:`DRAW_UNSTARTED_HERE`).
    """
    if job is None or (DRAW_UNSTARTED_HERE and job.cancel()):
        return None
    try:
        return job.result()
    except Exception:  # noqa: BLE001 - the executor failed: drawn here instead
        return None


def draw_examples_ahead(examples, case, executor) -> dict:
    """Start drawing the figures of the shown ones of ``examples`` on ``executor`` now.

    ``examples`` are :class:`RegimeExample` s as :func:`build_report` reads them
    (e.g. from the example files of a run, before the run's other results
    exist); ``case`` builds the model of the bearing forces. Returns
    ``{(source, label): future}`` for ``build_report(..., drawn=...)``, which
    takes a figure from there when the example it reads has that source and
    label, and draws it itself otherwise. ``gearbif run`` starts them while its
    continuation is still being computed.
    """
    from .report_examples import shown_examples

    jobs = {}
    for i, label in shown_examples(list(examples)):   # the report's choice and order
        ex = examples[i]
        if ex.simulation.success:
            jobs[(ex.source, label)] = executor.submit(example_part, ex.simulation, label, case)
    return jobs
