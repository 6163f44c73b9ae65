"""Data classes whose `__init__` is made when one is first constructed, not at import.

Python 3.11 builds every method a data class generates with exec, ~60 us each. The classes
of what the cache holds (the checked rules, the morph set, the profiles and plans) are
made once, when the cache is filled; a compile with a warm cache reads them back with
pickle, which calls no `__init__`. Their 37 `__init__`s were 2 ms of its start.
"""
from __future__ import annotations

import dataclasses


def stored(cls=None, /, **params):
    """`@dataclass(**params)`, its `__init__` the one dataclass makes, made on the first call."""
    def wrap(cls):
        cls = dataclasses.dataclass(cls, init=False, **params)

        def __init__(self, *args, **kwargs):
            cls.__init__ = _made_init(cls, params.get("frozen", False))
            cls.__init__(self, *args, **kwargs)

        cls.__init__ = __init__
        return cls
    return wrap if cls is None else wrap(cls)


def _made_init(cls, frozen: bool):
    """dataclass's `__init__` for cls: that of a data class deriving from it that adds no
    field, so it takes cls's fields, defaults, factories and `__post_init__`."""
    like = type(cls.__name__, (cls,), {"__module__": cls.__module__, "__qualname__": cls.__qualname__})
    return dataclasses.dataclass(like, eq=False, repr=False, frozen=frozen, match_args=False).__init__
