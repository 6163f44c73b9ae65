"""Morph sets: the named facial morphs a rule may constrain (morphsets/*.toml)."""
from __future__ import annotations

import dataclasses
import functools
import itertools
import re
from dataclasses import field

from azeec.base import cache
from azeec.base.diagnostics import CompileError, Span
from azeec.base.diagnostics import codes as diag
from azeec.base.records import stored
from azeec.base.resources import data
from azeec.data.suggestions import nearest
from azeec.data.tomlfile import loads


@stored(eq=False, repr=False)
class Morph:
    """One facial morph of the set: its id, region, side, AU and range."""
    id: str
    name: str
    region: str
    side: str
    au: int | None = None
    alt_of: str | None = None
    antagonist: str | None = None
    low: float = 0.0
    high: float = 1.0


@stored(eq=False, repr=False)
class Corrective:
    """A combination shape (morphsets/correctives.toml), driven at the product of its AUs' weights."""
    name: str
    aus: tuple[str, ...]


@stored(eq=False, repr=False)
class MorphSet:
    """The named morphs a rule may constrain, their aliases and correctives."""
    name: str
    title: str
    morphs: tuple[Morph, ...]
    aliases: dict[str, str]
    carried: dict[str, str] = field(default_factory=dict)   # id -> hand | body | head | eyes
    correctives: tuple[Corrective, ...] = ()    # morphsets/correctives.toml, in file order

    @property
    def ids(self) -> tuple[str, ...]:
        return tuple(m.id for m in self.morphs)

    def get(self, morph_id: str) -> Morph:
        return self._by_id[morph_id]

    def canonical(self, name: str) -> str | None:
        """The morph id a name stands for: an id, an alias (`smile`), a Blender shape-key
        name (`morph-AU12`), or None."""
        if name in self._by_id:
            return name
        if name.startswith("morph-") and name[6:] in self._by_id:
            return name[6:]
        return self.aliases.get(name)

    def carried_region(self, name: str) -> str | None:
        """hand, body, head or eyes for a morph azeec carries without animating it."""
        return self.carried.get(name)

    def suggestions(self, name: str) -> list[str]:
        return nearest(name, self._names)

    @functools.cached_property
    def _names(self) -> frozenset[str]:
        """Every name a misspelt morph is matched against, gathered once."""
        return frozenset(self._by_id) | frozenset(self.aliases) | frozenset(self.carried)

    def __post_init__(self):
        object.__setattr__(self, "_by_id", {m.id: m for m in self.morphs})


@functools.cache
def load_morphset(name: str = "azee94") -> MorphSet:
    """A shipped morph set: parsed once, then read from azeec's cache (keyed by its text)."""
    text = data("morphsets").joinpath(f"{name}.toml").read_text("utf-8")
    extra = data("morphsets").joinpath("correctives.toml")
    extra_text = extra.read_text("utf-8") if name == "azee94" and extra.is_file() else ""

    def build() -> MorphSet:
        morphset = parse_morphset(text, f"morphsets/{name}.toml")
        if extra_text:
            morphset = dataclasses.replace(morphset, correctives=parse_correctives(
                extra_text, "morphsets/correctives.toml", morphset))
        return morphset
    inputs = [(f"morphsets/{name}.toml", text), ("morphsets/correctives.toml", extra_text)]
    return cache.cached(f"morphset-{name}", inputs, build, MorphSet)


def parse_morphset(text: str, file: str) -> MorphSet:
    try:
        doc = loads(text)
    except ValueError as exc:
        raise CompileError(diag.malformed_morph_set(Span(file, 1, 1), exc=exc)) from None
    morphs = []
    for entry in doc.get("morph", []):
        try:
            low, high = entry.get("range", (0.0, 1.0))
            morphs.append(Morph(entry["id"], entry["name"], entry["region"], entry.get("side", "both"),
                                entry.get("au"), entry.get("alt_of"), entry.get("antagonist"),
                                float(low), float(high)))
        except (KeyError, TypeError, ValueError) as exc:
            raise CompileError(diag.malformed_morph_entry(Span(file, 1, 1), entry=entry, exc=exc)) from None
    ids = [m.id for m in morphs]
    if len(set(ids)) != len(ids):
        raise CompileError(diag.morph_id_twice(Span(file, 1, 1)))
    for m in morphs:
        if m.antagonist and m.antagonist not in ids:
            raise CompileError(diag.unknown_antagonist(Span(file, 1, 1), morph=m.id, antagonist=m.antagonist))
    carried: dict[str, str] = {}
    for region, patterns in doc.get("carried", {}).items():
        for pattern in patterns:
            for name in expand(pattern):
                if name in ids:
                    raise CompileError(diag.carried_and_animated(Span(file, 1, 1), name=name))
                carried[name] = region
    return MorphSet(doc.get("name", file), doc.get("title", ""), tuple(morphs), dict(doc.get("aliases", {})),
                    carried)


def expand(pattern: str) -> list[str]:
    """`index_{bend,hook}_{L,R}` -> index_bend_L, index_bend_R, index_hook_L, index_hook_R."""
    pieces = re.split(r"\{([^{}]*)\}", pattern)
    choices = [[p] if i % 2 == 0 else p.split(",") for i, p in enumerate(pieces)]
    return ["".join(c) for c in itertools.product(*choices)]


def parse_correctives(text: str, file: str, morphset: MorphSet) -> tuple[Corrective, ...]:
    """`[corrective."AU1+AU4"] aus = ["AU1", "AU4"]` entries, each naming morphs of the set."""
    try:
        doc = loads(text)
    except ValueError as exc:
        raise CompileError(diag.malformed_correctives(Span(file, 1, 1), exc=exc)) from None
    out = []
    for name, entry in doc.get("corrective", {}).items():
        aus = tuple(entry.get("aus", ()))
        unknown = [a for a in aus if a not in morphset._by_id]
        if len(aus) < 2 or unknown or name in morphset._by_id:
            raise CompileError(diag.corrective_needs_morphs(
                Span(file, 1, 1), name=name, unknown=f" (unknown: {', '.join(unknown)})" if unknown else ""))
        out.append(Corrective(name, aus))
    return tuple(out)
