"""The project's name and installed version, for provenance and cache keys (a light module: importlib.metadata)."""
from __future__ import annotations

from importlib import metadata

PROJECT = "ladder-ecu"


def project_version() -> str:
    """The installed project's version (importlib.metadata); "unknown" when it is not installed."""
    try:
        return metadata.version(PROJECT)
    except metadata.PackageNotFoundError:
        return "unknown"
