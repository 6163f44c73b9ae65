"""Where azeec's data lives: inside the installed package, never the cwd."""
from __future__ import annotations

from importlib import resources
from importlib.resources.abc import Traversable


def data(folder: str) -> Traversable:
    """One of the data folders: grammar, morphsets, templates, avatars."""
    return resources.files(f"azeec.{folder}")


def data_files(folder: str, suffix: str) -> list[Traversable]:
    return sorted((f for f in data(folder).iterdir() if f.name.endswith(suffix)), key=lambda f: f.name)
