"""Morph profiles: how the 94 AZee morphs map onto an avatar's morph targets.

A profile (morphsets/profiles/*.toml, or a user's file in the same format) gives
each AZee morph an *entry*: a weighted sum of the profile's target names, marked
exact or approximate.  Profiles come in three kinds:

  identity  the targets carry the AZee ids (the built-in bust)
  facs      targets named after FACS action units, recognised by pattern
  table     an explicit table (ARKit 52, VRM 1.0 presets, a user's names)

plan.py chooses a profile for each mesh node of one avatar and resolves every morph.
"""
from __future__ import annotations

import re
from dataclasses import field, replace
from pathlib import Path

from azeec.base import cache
from azeec.base.diagnostics import CompileError
from azeec.base.diagnostics import codes as diag
from azeec.base.limits import MAX_GAIN, MAX_PROFILE_BYTES, read_text
from azeec.base.records import stored
from azeec.data.tomlfile import loads, unknown_keys
from azeec.data.morphset import MorphSet, load_morphset
from azeec.base.resources import data

EXACT, APPROX, MISSING = "exact", "approx", "missing"
KINDS = ("identity", "facs", "table")
RANK = {EXACT: 2, APPROX: 1, MISSING: 0}
# What a profile's entries name: a target name (identity and table profiles), or in a FACS
# profile an action unit (au, side, variant) or another morph ("id", folded name).
Symbol = str | tuple[int, str, str] | tuple[str, str]


def fold(name: str) -> str:
    """Lower case, letters and digits only: `mouth_Smile-Left` -> `mouthsmileleft`."""
    return re.sub(r"[^0-9a-z]", "", name.lower())


@stored(eq=False, repr=False)
class Entry:
    """One way a profile moves an AZee morph: its targets and their gains."""
    quality: str                      # exact | approx
    targets: tuple[tuple[Symbol, float], ...]   # (symbol, gain)
    note: str = ""


@stored(eq=False, repr=False)
class Profile:
    """How one kind of avatar names its morph targets (morphsets/profiles/)."""
    name: str
    title: str
    kind: str
    priority: int = 0
    entries: dict[str, tuple[Entry, ...]] = field(default_factory=dict)   # morph -> alternatives
    vocabulary: tuple[str, ...] = ()
    facs: dict = field(default_factory=dict)
    source: str = ""

    # -- matching a node's target names ------------------------------------------------
    def symbols(self, names: tuple[str, ...], binds: dict[str, list[tuple[int, float]]] | None = None
                ) -> dict[Symbol, list[tuple[int, float]]]:
        """The profile's symbols found among one node's target names: symbol -> [(index, weight)]."""
        if self.kind == "identity":
            index = {}
            for i, n in enumerate(names):
                index.setdefault(n, [(i, 1.0)])
            return index
        if self.kind == "facs":
            found: dict[Symbol, list[tuple[int, float]]] = {}
            for i, n in enumerate(names):
                key = facs_key(n, self.facs)
                if key is not None:
                    found.setdefault(key, [(i, 1.0)])
            return found
        folded: dict[str, int] = {}
        tails: dict[str, int] = {}
        for i, n in enumerate(names):
            folded.setdefault(fold(n), i)
            tails.setdefault(fold(re.split(r"[.:|]", n)[-1]), i)
        found = {}
        for symbol in self.vocabulary:
            key = fold(symbol)
            if binds and key in binds:
                found[symbol] = list(binds[key])
            elif key in folded:
                found[symbol] = [(folded[key], 1.0)]
            elif key in tails:
                found[symbol] = [(tails[key], 1.0)]
        return found


# -- loading ------------------------------------------------------------------------------

def builtin_names() -> list[str]:
    return sorted(f.name[:-5] for f in data("morphsets").joinpath("profiles").iterdir() if f.name.endswith(".toml"))


def load_profile(name: str, morphset: MorphSet | None = None) -> Profile:
    if name not in builtin_names():
        raise CompileError(diag.unknown_profile(name=name,
                                                hint="profiles: " + ", ".join(builtin_names()) + "; or --profile-file FILE"))
    text = data("morphsets").joinpath("profiles").joinpath(f"{name}.toml").read_text("utf-8")
    return parse_profile(text, f"morphsets/profiles/{name}.toml", morphset)


def load_profile_file(path: Path, morphset: MorphSet | None = None) -> Profile:
    try:
        text = read_text(path, "profile file", MAX_PROFILE_BYTES)
    except CompileError as exc:
        d = exc.diagnostics[0]
        raise CompileError(diag.profile_unreadable(message=d.message, hint=d.hint) if d.code in ("E301", "E302")
                           else replace(d, span=None)) from None
    return parse_profile(text, str(path), morphset, user=True)


def corrective_names(morphset: MorphSet) -> tuple[str, ...]:
    """The correctives a profile may map too (AU12+AU25 ...), beside the morphs."""
    return tuple(c.name for c in morphset.correctives)


def shipped_texts() -> list[tuple[str, str]]:
    """The files the shipped profiles' entries depend on: the morph set, its correctives,
    and the profiles themselves, as (label, text) for azeec's cache."""
    folder = data("morphsets")
    texts = [(f"morphsets/{f}", folder.joinpath(f).read_text("utf-8")) for f in ("azee94.toml", "correctives.toml")]
    return texts + [(f"morphsets/profiles/{n}.toml", folder.joinpath("profiles", f"{n}.toml").read_text("utf-8"))
                    for n in builtin_names()]


def builtin_profiles(morphset: MorphSet | None = None) -> list[Profile]:
    """Every shipped profile, parsed once and then read from azeec's cache
    (keyed by the files' text)."""
    if morphset is not None:
        return [load_profile(n, morphset) for n in builtin_names()]
    return cache.cached("profiles", shipped_texts(), lambda: [load_profile(n) for n in builtin_names()], list)


PROFILE_KEYS = ("name", "title", "kind", "priority", "extends", "morph", "vocabulary", "separators", "sides",
                "names", "stand_in", "joints")     # joints: the head, neck and eye nodes (azeec/pipeline/joints.py)


def parse_profile(text: str, source: str, morphset: MorphSet | None = None, user: bool = False) -> Profile:
    morphset = morphset or load_morphset()

    def bad(message: str):
        return CompileError(diag.profile_problem(source=source, message=message))
    try:
        doc = loads(text)
    except ValueError as exc:
        raise bad(f"not valid TOML: {exc}") from None
    if user:
        problems = unknown_keys(doc, PROFILE_KEYS, text, source, diag.unknown_profile_key, "a profile")
        if problems:
            raise CompileError(problems)
    _check_types(doc, bad)
    base = None
    if doc.get("extends"):
        base = load_profile(str(doc["extends"]), morphset)
    kind = doc.get("kind", base.kind if base else "table")
    if kind not in KINDS:
        raise bad(f"kind must be one of {', '.join(KINDS)}, not {kind!r}")
    if base is not None and base.kind != "table" and doc.get("morph"):
        raise bad(f"a profile can add a [morph] table only to a table profile, and {base.name} is {base.kind}")
    name = str(doc.get("name", Path(source).stem))
    profile = Profile(name, str(doc.get("title", name)), kind, int(doc.get("priority", 50 if user else 0)),
                      dict(base.entries) if base else {}, tuple(base.vocabulary) if base else (),
                      dict(base.facs) if base else {}, source)
    if kind == "identity":
        profile.entries = {m: (Entry(EXACT, ((m, 1.0),)),) for m in (*morphset.ids, *corrective_names(morphset))}
        return profile
    if kind == "facs":
        profile.facs = _facs_config(doc, morphset, bad) if base is None else profile.facs
        profile.entries = _facs_entries(morphset, profile.facs)
        return profile
    ids = set(morphset.ids) | set(corrective_names(morphset))
    vocabulary = dict.fromkeys(profile.vocabulary)     # ordered, and a set for the membership tests
    for morph, spec in (doc.get("morph") or {}).items():
        canonical = morph if morph in ids else morphset.canonical(morph)
        if canonical is None or canonical not in ids:
            hint = morphset.suggestions(morph)
            raise bad(f"unknown AZee morph {morph!r}" + (f" (did you mean {' or '.join(hint)}?)" if hint else ""))
        alternatives = spec if isinstance(spec, list) else [spec]
        entries = []
        for alt in alternatives:
            if not isinstance(alt, dict):
                raise bad(f"{morph}: expected {{ exact = {{...}} }} or {{ approx = {{...}} }}")
            qualities = [q for q in (EXACT, APPROX) if q in alt]
            unknown = set(alt) - {EXACT, APPROX, "note"}
            if len(qualities) != 1 or unknown:
                raise bad(f"{morph}: each mapping has exactly one of `exact` or `approx` (and an optional `note`)")
            targets = alt[qualities[0]]
            if not isinstance(targets, dict) or not targets:
                raise bad(f"{morph}: `{qualities[0]}` must be a table of target = gain")
            pairs = []
            for target, gain in targets.items():
                if not isinstance(gain, (int, float)) or isinstance(gain, bool) or not abs(gain) <= MAX_GAIN:
                    raise bad(f"{morph}: the gain of {target} must be a number between -{MAX_GAIN:g} and {MAX_GAIN:g}")
                pairs.append((str(target), float(gain)))
                vocabulary.setdefault(str(target))
            entries.append(Entry(qualities[0], tuple(pairs), str(alt.get("note", ""))))
        if not entries:
            profile.entries.pop(canonical, None)     # `AU4 = []` removes an inherited mapping
        else:
            profile.entries[canonical] = tuple(entries)
    for target in doc.get("vocabulary", []):
        vocabulary.setdefault(str(target))
    profile.vocabulary = tuple(vocabulary)
    return profile


def _check_types(doc: dict, bad) -> None:
    """Every field a profile may hold, of the type it must have, before any is used."""
    def expect(key: str, kinds, what: str, value=None) -> None:
        value = doc.get(key) if value is None else value
        if value is not None and (not isinstance(value, kinds) or isinstance(value, bool)):
            raise bad(f"`{key}` must be {what}, not {_toml_type(value)}")
    for key in ("name", "title", "kind", "extends", "separators"):
        expect(key, str, "a string")
    expect("priority", int, "an integer")
    if isinstance(doc.get("priority"), int) and not -1000 <= doc["priority"] <= 1000:
        raise bad("`priority` must be between -1000 and 1000")
    for key in ("sides", "names", "stand_in", "morph"):
        expect(key, dict, "a table")
    expect("vocabulary", list, "an array of strings")
    if not all(isinstance(v, str) for v in doc.get("vocabulary") or []):
        raise bad("`vocabulary` must be an array of strings")
    for side, words in (doc.get("sides") or {}).items():
        if not isinstance(words, list) or not words or not all(isinstance(w, str) and w for w in words):
            raise bad(f"`sides.{side}` must be an array of words")
    for au, spellings in (doc.get("names") or {}).items():
        if not au.isdigit() or len(au) > 3 or not isinstance(spellings, list) \
                or not all(isinstance(n, str) for n in spellings):
            raise bad(f"`names.{au}`: expected an AU number = an array of names")
    for au, other in (doc.get("stand_in") or {}).items():
        if not au.isdigit() or len(au) > 3 or isinstance(other, bool) or not isinstance(other, int) \
                or not 0 <= other < 1000:
            raise bad(f"`stand_in.{au}`: expected an AU number = another AU number")


def _toml_type(value) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string", list: "an array",
            dict: "a table"}.get(type(value), "a date or time")


# -- FACS names ---------------------------------------------------------------------------

def _facs_config(doc: dict, morphset: MorphSet, bad) -> dict:
    seps = re.escape(str(doc.get("separators", "_-. :|")))
    sides = doc.get("sides", {"L": ["l", "left"], "R": ["r", "right"]})
    names: dict[int, set[str]] = {}
    for au, spellings in (doc.get("names") or {}).items():
        names.setdefault(int(au), set()).update(fold(s) for s in spellings)
    for m in morphset.morphs:    # the seed's own names, without "(Left)" or "(Alternative)"
        if m.au is not None and not m.alt_of:
            names.setdefault(m.au, set()).add(fold(re.sub(r"\(.*?\)", "", m.name)))
    stand_in = {int(k): int(v) for k, v in (doc.get("stand_in") or {}).items()}
    return {"seps": seps, "sides": {s: [w.lower() for w in ws] for s, ws in sides.items()},
            "names": names, "stand_in": stand_in}


def facs_key(name: str, config: dict):
    """(au, side, variant) for an AU-style name, ("id", folded) for other AZee-style names, else None."""
    seps = config["seps"]
    sides = config["sides"]
    low = name.lower()
    m = re.match(rf"^(?P<prefix>(?:.*[{seps}])?)au[{seps}]?0*(?P<num>\d+)(?P<rest>.*)$", low)
    if not m:
        return None
    prefix, rest = m.group("prefix"), m.group("rest")
    if rest[:1].isdigit():
        return None
    side = "both"
    for s, words in sides.items():
        long = [w for w in words if len(w) > 1]
        short = [w for w in words if len(w) == 1]
        suffix = rf"(?:[{seps}]?(?:{'|'.join(map(re.escape, long))})|[{seps}](?:{'|'.join(map(re.escape, short))}))$"
        hit = re.search(suffix, rest) if (long or short) else None
        if hit is None and rest in short:
            hit = re.search(r".*$", rest)
        if hit is not None:
            side, rest = s, rest[:hit.start()]
            break
        front = re.search(rf"(?:^|[{seps}])(?:{'|'.join(map(re.escape, words))})[{seps}]$", prefix)
        if front is not None:
            side = s
            break
    variant = fold(rest)
    au = int(m.group("num"))
    if variant and variant in config["names"].get(au, ()):
        variant = ""
    return (au, side, variant)


def _morph_key(morph_id: str, config: dict):
    key = facs_key(morph_id, config)
    return key if key is not None else ("id", fold(morph_id))


def _facs_entries(morphset: MorphSet, config: dict) -> dict[str, tuple[Entry, ...]]:
    entries = {}
    for m in morphset.morphs:
        key = _morph_key(m.id, config)
        alternatives = [Entry(EXACT, ((key, 1.0),))]
        if key[0] != "id" and key[1] == "both":
            au, _, variant = key
            alternatives.append(Entry(EXACT, (((au, "L", variant), 1.0), ((au, "R", variant), 1.0)),
                                      f"from AU{au} left + right"))
        if key[0] != "id" and key[0] in config["stand_in"]:
            other = config["stand_in"][key[0]]
            alternatives.append(Entry(APPROX, (((other,) + key[1:], 1.0),), f"AU{other} stands in for AU{key[0]}"))
        entries[m.id] = tuple(alternatives)
    return entries


def facs_other_symbols(names, config) -> dict[Symbol, list[tuple[int, float]]]:
    """Non-AU targets (tongue_out ...) for the FACS profile: after an optional prefix."""
    found = {}
    seps = config["seps"]
    for i, n in enumerate(names):
        if facs_key(n, config) is not None:
            continue
        tail = re.split(rf"[{seps}](?=[a-z])", n.lower())
        for k in range(len(tail)):
            found.setdefault(("id", fold("_".join(tail[k:]))), [(i, 1.0)])
    return found
