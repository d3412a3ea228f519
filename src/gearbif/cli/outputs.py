"""Output paths of the CLI, checked before anything is computed.

A long sweep or map must not end in an error because ``--out`` names a
directory or a folder that does not exist, and an empty name must not be
silently ignored: every command checks its output options first, with a
one-line :class:`~gearbif.model.case.CaseError` naming the option.
"""

from __future__ import annotations

import os

from gearbif.model.case import CaseError


def check_output_file(flag: str, path: str | None, suffixes: tuple[str, ...] = (), *,
                      need_folder: bool = True) -> str | None:
    """Check a file to be written (None: option not given).

    Refused: an empty name, a name without one of ``suffixes`` (when given),
    an existing directory, a folder that does not exist (unless
    ``need_folder`` is False: the writer creates it).
    """
    if path is None:
        return None
    if not path.strip():
        raise CaseError(f"{flag}: needs a file name, got {path!r}")
    if suffixes and not path.lower().endswith(suffixes):
        kinds = " or ".join(suffixes)
        raise CaseError(f"{flag}: must name a {kinds} file, got {path!r}")
    if os.path.isdir(path):
        raise CaseError(f"{flag}: '{path}' is a directory, not a file")
    if os.path.exists(path) and not os.path.isfile(path):   # a FIFO or a device would block
        raise CaseError(f"{flag}: '{path}' exists and is not a regular file")
    folder = os.path.dirname(os.path.abspath(path))
    if need_folder and not os.path.isdir(folder):
        raise CaseError(f"{flag}: folder '{folder}' does not exist")
    return path


def check_output_folder(flag: str, path: str | None) -> str | None:
    """Check a folder to be created or filled (None: option not given)."""
    if path is None:
        return None
    if not path.strip():
        raise CaseError(f"{flag}: needs a folder name, got {path!r}")
    if os.path.exists(path) and not os.path.isdir(path):
        raise CaseError(f"{flag}: '{path}' exists and is not a folder")
    return path
