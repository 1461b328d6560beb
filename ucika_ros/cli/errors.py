"""Errors the ``ucika`` command prints as one line, without a traceback."""


class UserError(Exception):
    """Bad input or an unreadable file: printed as ``ucika CMD: error: ...``, exit status 2."""
