"""Data classes whose methods are made when one is first called, not at import.

Python 3.11 builds every method a data class generates with exec, ~60 us each, and a
one-sign compile loads dozens of data classes whose generated methods it mostly never
calls. `record` is `dataclass` with the same parameters, whose `__init__`, `__repr__`,
`__eq__`, order and `__hash__` are made, by dataclass itself, the first time each is called.
A frozen class's `__init__` is made at import all the same: made later (on a frozen twin)
it would cost a `__setattr__` and a `__delattr__` more.

`stored` is for the classes of what the cache holds (the checked rules, the morph set, the
profiles and plans): a compile with a warm cache reads them back with pickle, which calls no
`__init__`, so theirs is made on first use, frozen or not.

Of the exec, nearly all the time is compiling the method's text (a one-sign compile: 61
texts, 10 ms of its ~175 ms on a busy machine; running them, 0.1 ms). So what dataclass
compiles for a record is kept in azeec's cache (`compiled`, by text), and written back by
`keep_compiled` when a run compiled something new.
"""
from __future__ import annotations

import builtins
import dataclasses
import marshal
import sys
import threading
import types

from azeec.base import cache

ORDER = ("__lt__", "__le__", "__gt__", "__ge__")


def record(cls=None, /, **params):
    """`@dataclass(**params)`, each method it writes made on its first call (a frozen
    class's `__init__` at once)."""
    return _made_on_use(cls, params, init_later=not params.get("frozen", False))


def stored(cls=None, /, **params):
    """`@record(**params)`, its `__init__` made on first use even when frozen."""
    return _made_on_use(cls, params, init_later=True)


def declared(cls) -> dict:
    """The parameters a record was declared with (what dataclass would have been given)."""
    return cls.__record__


def _made_on_use(cls, params: dict, init_later: bool):
    def wrap(cls):
        wanted = {"init": True, "repr": True, "eq": True, "order": False, "unsafe_hash": False, "frozen": False,
                  **params}
        if wanted["order"] and not wanted["eq"]:
            raise ValueError("eq must be true if order is true")      # as dataclass says
        own = vars(cls)
        own_hash = "__hash__" in own and not (own["__hash__"] is None and "__eq__" in own)   # dataclass's test
        cls = _dataclass(cls, **{**wanted, "init": wanted["init"] and not init_later, "repr": False,
                                            "eq": False, "order": False, "unsafe_hash": False})
        later = {"__init__": wanted["init"] and init_later, "__repr__": wanted["repr"], "__eq__": wanted["eq"],
                 **dict.fromkeys(ORDER, wanted["order"])}
        if not own_hash:                    # dataclass's choice, when the class has none of its own
            if wanted["unsafe_hash"] or wanted["eq"] and wanted["frozen"]:
                later["__hash__"] = True
            elif wanted["eq"]:
                cls.__hash__ = None
        for name, made in later.items():
            if made and (name == "__hash__" or name not in vars(cls)):   # as dataclass, the class's own are kept
                setattr(cls, name, _on_first_call(cls, name, wanted["frozen"]))
        cls.__record__ = dict(params)
        return cls
    return wrap if cls is None else wrap(cls)


def _on_first_call(cls, name: str, frozen: bool):
    def first(self, *args, **kwargs):
        setattr(cls, name, _written(cls, name, frozen))
        return getattr(cls, name)(self, *args, **kwargs)
    first.__name__, first.__qualname__ = name, f"{cls.__qualname__}.{name}"
    return first


def _written(cls, name: str, frozen: bool):
    """The method dataclass writes for cls: that of a data class deriving from it that adds no
    field, so it has cls's fields, defaults, factories and `__post_init__`. (A twin without a
    docstring would have dataclass make it one from its signature, 0.1 ms.)"""
    like = type(cls.__name__, (cls,), {"__module__": cls.__module__, "__qualname__": cls.__qualname__,
                                       "__doc__": cls.__doc__ or cls.__name__})
    made = _dataclass(like, init=name == "__init__", repr=name == "__repr__",
                                 eq=name == "__eq__" or name in ORDER, order=name in ORDER,
                                 unsafe_hash=name == "__hash__", frozen=frozen, match_args=False)
    return vars(made)[name]


_state = threading.Lock()          # guards only _active and the module global; never held across user code
_active = 0
_NONE = object()
_before = _NONE
_making = threading.local()
_codes: dict | None = None
_new = False


def _dataclass(cls, **params):
    """`dataclasses.dataclass(cls, **params)`, the code of each method it writes compiled once."""
    global _active, _before
    with _state:
        if _active == 0:
            _before = vars(dataclasses).get("exec", _NONE)
            dataclasses.exec = _exec
        _active += 1
    depth = getattr(_making, "depth", 0)
    _making.depth = depth + 1
    try:
        return dataclasses.dataclass(cls, **params)
    finally:
        _making.depth = depth
        with _state:
            _active -= 1
            if _active == 0:
                if _before is _NONE:
                    del dataclasses.exec
                else:
                    dataclasses.exec = _before


def _exec(text, globals=None, locals=None):
    """dataclass's exec of a method's text, from the code compiled for that text before."""
    global _new
    if not getattr(_making, "depth", 0):      # another thread's plain data class: compiled as dataclasses would
        return builtins.exec(compile(text, "<string>", "exec", dont_inherit=True), globals, locals)
    codes = compiled()
    code = codes.get(text)
    if type(code) is not types.CodeType:
        code = codes[text] = compile(text, "<string>", "exec", dont_inherit=True)   # as exec(text) compiles
        _new = True
    return builtins.exec(code, globals, locals)


def _entry() -> str:
    return cache.entry("records", [("python", sys.version)])


def compiled() -> dict:
    """The code compiled so far for record methods, by text: this process's, and what the
    cache kept from earlier runs."""
    global _codes
    if _codes is None:
        _codes = _codes_in(cache.load(_entry()))
    return _codes


def _codes_in(entry) -> dict:
    """The code a records entry holds, by text ({} for anything else)."""
    try:
        kept = marshal.loads(entry) if isinstance(entry, bytes) else None
    except (ValueError, EOFError, TypeError):
        kept = None
    return kept if isinstance(kept, dict) else {}


def keep_compiled() -> None:
    """Write what this run compiled back to the cache, if it compiled anything new, beside
    what the cache holds by then (a `-j` run's workers and the parent each add theirs, one
    at a time)."""
    global _new
    if _new and _codes is not None:
        cache.update(_entry(), lambda entry: marshal.dumps({**_codes_in(entry), **_codes}))
        _new = False
