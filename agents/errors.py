"""Exceptions the commands report as bad input (one line, exit 2; :func:`agents.cli.user_errors`)."""

from __future__ import annotations


class MissingExtraError(ImportError):
    """An optional dependency is not installed; the message says how to install it (one line)."""
