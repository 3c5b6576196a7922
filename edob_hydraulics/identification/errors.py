"""
The errors of plant identification: each message is one line naming what is missing.

A message never holds a file's contents, only its path and what is wrong with it.
"""


class IdentificationError(ValueError):
    """A recording cannot be identified from; the message names what is missing."""


class RefusedRecording(IdentificationError):
    """A recording refused before any fit: too short, no excitation, saturated, no topics."""
