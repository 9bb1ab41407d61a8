"""The error a bad campaign file raises: it names the file, the key and the reason."""

from __future__ import annotations

from bench.tomlfile import FileKeyError


class CampaignError(FileKeyError):
    """A campaign file (or results directory) cannot be used; nothing has moved."""
