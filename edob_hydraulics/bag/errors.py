"""
The errors of bag reading: each message is one line that names the bag and the problem.

A message never holds the bag's contents (no YAML snippet, no message bytes), only its path,
a topic or key name and what is wrong with it.
"""


class BagError(Exception):
    """A bag cannot be read or does not hold the topic contract; one line naming why."""


class CustomDataError(BagError):
    """A ``custom_data`` entry of the package (``edob_hydraulics.*``) has a bad value."""
