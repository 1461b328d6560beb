"""The ``ucika`` command line."""
