"""Errors the ``ucika`` command prints as one line, without a traceback."""


class UserError(Exception):
    """Bad input or an unreadable file: printed as ``ucika CMD: error: ...``, exit status 2."""


def one_line(error: object, limit: int = 1000) -> str:
    """An error's text as one line of at most about ``limit`` characters: a message that
    quotes a huge value (a 5 MB string parameter) names it without echoing it whole."""
    text = " ".join(str(error).split("\n"))
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(text)} characters)"
