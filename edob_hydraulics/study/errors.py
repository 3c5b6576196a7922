"""
The errors of a study, in one module.

Each message names the study file and the key at fault (``study.yaml: vary.grid.arc.k1:
...``), never the file's contents beyond the key and a short value.
"""


class StudyError(ValueError):
    """A study file, or the plan it asks for, is invalid; the message names the key."""


class DirectoryError(ValueError):
    """The output directory is not a sweep's own, of this study; the message names it, why."""


class SchedulerError(RuntimeError):
    """The Dask scheduler of ``--scheduler`` cannot be reached; the message names it."""


class SchedulerLostError(RuntimeError):
    """The Dask scheduler went away during a study; the rows written so far are kept."""
