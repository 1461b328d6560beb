"""The one error type of the bag layer."""


class BagError(Exception):
    """A bag cannot be written or read as asked. The message is one line a user can act on."""
