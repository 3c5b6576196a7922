"""
The command-line tools: each module parses its arguments and dispatches, nothing else.

``sim`` is ``edob-sim``, ``evaluate`` is ``edob-evaluate``, ``run`` is ``edob-run``.
"""
