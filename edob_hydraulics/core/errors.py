"""
The errors of the core, in one module: each names the parameter, file or value at fault.

Both are ValueErrors, so a caller that does not care which kind of input was bad can catch
ValueError. A message never holds the contents of a file, only its name and what is wrong.
"""


class ParameterError(ValueError):
    """A parameter file, name or value is invalid; the message names the culprit."""


class TrajectoryError(ValueError):
    """A trajectory cannot be built; the message names the culprit."""
