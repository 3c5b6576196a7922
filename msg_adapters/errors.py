"""The error every decoder raises: a short reason to count drops by, and a detail."""


class MessageError(ValueError):
    """A message does not fit its layout; ``reason`` is a short key to count drops by."""

    def __init__(self, reason, detail=''):
        super().__init__(f'{reason}: {detail}' if detail else reason)
        self.reason = reason
