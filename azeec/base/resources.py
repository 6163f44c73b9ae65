"""Where azeec's data lives: inside the installed package, never the cwd."""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from importlib.resources.abc import Traversable

PACKAGE = Path(__file__).parent.parent   # the azeec package, beside its data folders
DATA_FOLDERS = ("avatars", "grammar", "morphsets", "templates")


def installed_roots() -> list[Path]:
    """Where azeec's own files really are (a data folder may be a link, as in a checkout)."""
    return [PACKAGE.resolve(), *((PACKAGE / f).resolve() for f in DATA_FOLDERS)]


def data(folder: str) -> Traversable:
    """One of the data folders: grammar, morphsets, templates, avatars. A package on
    disk (any pip install) is read from its own folder; importlib.resources serves the
    rest (zip imports), since its first call costs more than a one-sign parse."""
    here = PACKAGE / folder
    if here.is_dir():
        return here
    from importlib import resources
    return resources.files(f"azeec.{folder}")


def data_files(folder: str, suffix: str) -> list[Traversable]:
    return sorted((f for f in data(folder).iterdir() if f.name.endswith(suffix)), key=lambda f: f.name)
