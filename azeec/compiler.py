"""The pipeline, stage by stage: parse -> resolve -> schedule -> keys -> export.

A library call leaves the interpreter as it found it (the collector, the recursion limit,
the stack size; it never ends the process). The front ends run it through
azeec.base.limits.run_deep (a deep stack, the collector paused); the command line also
keeps the collector off and ends with os._exit (azeec.cli.app.run)."""
from __future__ import annotations

import contextlib
from collections.abc import Callable
from contextlib import AbstractContextManager
from dataclasses import replace
from pathlib import Path

from azeec.base.diagnostics import CompileError, Diagnostic, Sources, Span
from azeec.base.diagnostics import codes as diag
from azeec.base.limits import MAX_PROFILE_BYTES, MAX_SAMPLES, inputs_read, note_reads, read_text, reads_since, text_read
from azeec.base.records import record
from azeec.data.library import load_library, set_combine
from azeec.data.morphset import load_morphset
from azeec.gltf.avatar import load_avatar
from azeec.gltf.container import GlbFile
from azeec.gltf.export import bind, export_file, overflow_warnings, with_eye_looks
from azeec.language.parse import parse
from azeec.language.syntax import Module
from azeec.pipeline.blinks import with_blinks
from azeec.pipeline.joints import eye_morph_curves, find_rig, local_rotations, missing_bone_warnings
from azeec.pipeline.joint_keys import RotationKeys, bone_keys
from azeec.pipeline.keys import KeyOptions, Keyframes, place_keys
from azeec.pipeline.resolve import resolve
from azeec.pipeline.schedule import DEFAULT_COMBINE, Timeline, schedule
from azeec.pipeline.score import Score


@record(frozen=True, eq=False, repr=False)
class Options:
    """A compile's settings, the command line's flags; every default is here."""
    notation: str = "auto"
    rest: float = 0.5                 # seconds of neutral face around the utterances
    interpolation: str = "linear"     # "linear": adaptive LINEAR keys; "cubic": CUBICSPLINE
    sample_fps: float | None = None   # LINEAR keys resampled at a frame rate instead
    lexicons: tuple[Path, ...] = ()
    rules: tuple[Path, ...] = ()      # the user's own rule definitions, on top of templates/
    avatar: Path | None = None
    animation_name: str = "utterance"
    link_gap: float = 0.4             # longest gap bridged by an intermediate block
    combine: Path | None = None       # combination policies instead of templates/combine.toml
    profile: str | None = None        # morph profile forced by name (default: detected per mesh)
    profile_file: Path | None = None  # a user's morph profile (TOML), forced
    blinks: bool = False              # a natural blink between each two utterances (--blinks)


@record(frozen=True, eq=False, repr=False)
class Result:
    """What each stage handed the next, and every warning on the way. A lean compile (the
    command line's) keeps none of module, score and timeline, and its glb is a GlbFile."""
    module: Module | None               # parse: the utterances as written
    score: Score | None                 # resolve: timed blocks (with --blinks, the blinks too)
    timeline: Timeline | None           # schedule: a motion curve per morph (with the eyeLook* morphs, if any)
    keyframes: Keyframes | None         # keys: the keys of every moving morph, as written (None: keys=False)
    rotations: dict[str, RotationKeys]  # keys: bone (head, neck, eye) -> its rotation keys
    glb: bytes | GlbFile | None         # export: the .glb file; None when compiled with export=False
    diagnostics: tuple[Diagnostic, ...] = ()   # warnings and notes (errors raise CompileError)
    duration: float = 0.0               # seconds, the score's


class Shared:
    """What the compiles of one batch load once (the command line's `compile A B ...`): the
    library and the avatar, by the options that name them. The files a load read are noted
    as read by every compile that reuses it (its E303 check, its depfile). A load that
    fails is not kept: each compile reports it."""

    def __init__(self) -> None:
        self._loaded: dict[tuple, tuple[object, dict]] = {}

    def get(self, key: tuple, load: Callable[[], object]):
        if key in self._loaded:
            value, reads = self._loaded[key]
            note_reads(reads)
            return value
        before = inputs_read()
        value = load()
        self._loaded[key] = (value, reads_since(before))
        return value


def _load_library(options: Options):
    library = load_library(list(options.lexicons), list(options.rules))
    if options.combine is not None:
        set_combine(library, read_text(options.combine, "combination file", MAX_PROFILE_BYTES), str(options.combine))
    return library


Clock = Callable[[str], AbstractContextManager]
"""clock(stage) -> a context around that stage's work: bench/ times the stages through it."""


def _untimed(stage: str) -> AbstractContextManager:
    return contextlib.nullcontext()


def compile_source(text: str, file: str, options: Options = Options(), sources: Sources | None = None,
                   export: bool = True, clock: Clock = _untimed, shared: Shared | None = None,
                   keys: bool = True, correctives: bool = True, lean: bool = False) -> Result:
    """Run the pipeline; raises CompileError with every error found. `clock` is told
    each stage as it runs (library, morphset, parse, resolve, schedule, keys, avatar
    load, bind, export); `shared` keeps the library and avatar for the next compile.
    keys=False stops after schedule, where the last diagnostic of the input is found
    (check, plot): keys were 55% of checking 8,000 unknown signs, and no one read them;
    correctives=False (check) schedules no corrective curves, which report nothing.
    lean=True (the command line, which writes the file and the diagnostics only): each
    stage's product is let go once the next stage has what it needs of it, the syntax
    tree after resolve, the score after schedule, the curves before the file is built,
    and the file is a GlbFile, written piece by piece: at 100,000 applications each of
    them is hundreds of MB at the peak."""
    sources = sources if sources is not None else Sources()
    sources.add(file, text)
    shared = shared if shared is not None else Shared()
    try:
        with clock("library"):
            library = shared.get(("library", options.lexicons, options.rules, options.combine),
                                 lambda: _load_library(options))
    except CompileError as exc:   # quote the user's lexicon/rules lines under their errors, as they were read
        for path in (*options.lexicons, *options.rules):
            if any(d.span and d.span.file == str(path) for d in exc.diagnostics) and text_read(path) is not None:
                sources.add(str(path), text_read(path))
        raise
    for name, body in library.sources.items():
        sources.add(name, body)
    with clock("morphset"):
        morphset = load_morphset()
    diagnostics = list(library.diagnostics)
    with clock("parse"):
        module = parse(text, file, options.notation)
    if not module.utterances:
        raise CompileError(diag.nothing_to_animate(Span(file, 1, 1),
                                                   why="only comments" if text.strip() else "it is empty"))
    with clock("resolve"):
        score = resolve(module, library, morphset, {file}, rest=options.rest)
    diagnostics += score.diagnostics
    if options.blinks:
        score = with_blinks(score, [u.span for u in module.utterances])
    if lean:
        module = None
    duration = score.duration

    combine_file = str(options.combine) if options.combine is not None else DEFAULT_COMBINE
    with clock("schedule"):
        timeline = schedule(score, library, morphset, options.link_gap, combine_file, correctives,
                            motions_kept=not lean)   # the motions hold the blocks; keys and export need the curves
    diagnostics += timeline.diagnostics
    if lean:
        score = None

    key_options = KeyOptions(options.interpolation, options.sample_fps)

    def keys_of(timeline: Timeline) -> Keyframes:
        with clock("keys"):
            return place_keys(timeline, key_options, release=lean)
    if not keys:
        return Result(module, score, timeline, None, {}, None, tuple(diagnostics), duration)
    if options.sample_fps:
        _sampling_within_budget(timeline, options.sample_fps)
    keyframes = keys_of(timeline)
    glb = None
    if not export:
        rotations = bone_keys(timeline, key_options)
    else:
        with clock("avatar load"):
            avatar = shared.get(("avatar", options.avatar), lambda: load_avatar(options.avatar))
        curves = timeline.curves

        def uses(morph: str) -> list[str]:     # asked only for a morph the avatar lacks
            return list(dict.fromkeys(f"{c.rule} ({c.origin})" for c in curves[morph].sources()))
        found = find_rig(avatar.gltf, options.profile_file)
        with_looks = keyframes
        if not found.bones.get("eye"):          # eyes by ARKit eyeLook* morphs, where there are any
            looks = eye_morph_curves(timeline, [n for t in avatar.targets for n in t.names])
            if looks:
                found = replace(found, bones={**found.bones, "eye": ()})     # turned by morphs: no W304
                both = replace(timeline, curves={**curves, **looks})
                with_looks = keys_of(both)
        with clock("bind"):
            bindings, problems = bind(avatar, with_looks, options.profile, options.profile_file, uses,
                                      known=keyframes.morphs)
        if with_looks is not keyframes:
            bindings = with_eye_looks(avatar, with_looks, bindings, len(keyframes.morphs))
            keyframes, timeline = with_looks, both     # traced like the morphs
        diagnostics += problems
        if lean:        # the morphs' curves are keyed and their sources named: the joints need only their channels
            timeline, both, curves, uses = replace(timeline, curves={}), None, None, None
        rotations = bone_keys(timeline, key_options)
        with clock("export"):
            diagnostics += overflow_warnings(avatar, keyframes, bindings)
        turned = [(j.node, keys.times, local_rotations(j, keys.angles, found.facing))
                  for bone, keys in rotations.items() for j in found.bones.get(bone, ())]
        diagnostics += missing_bone_warnings(avatar.source, found, timeline)
        if lean:
            timeline = None
        with clock("export"):
            glb = export_file(avatar, keyframes, bindings, options.animation_name, turned)
        if not lean:
            glb = bytes(glb)
    return Result(module, score, timeline, keyframes, rotations, glb, tuple(diagnostics), duration)


def _sampling_within_budget(timeline: Timeline, fps: float) -> None:
    """E116 before --sample builds its keys: a sample per frame where each morph is under
    way (its track holds those; elsewhere it rests at 0), counted from the curves' spans."""
    samples = sum(curve.frames_under_way(fps) for curve in timeline.curves.values())
    if samples > MAX_SAMPLES:
        raise CompileError(diag.too_many_samples(fps=fps, duration=timeline.duration, morphs=len(timeline.curves),
                                                 samples=samples, limit=MAX_SAMPLES))


def compile_file(path: Path, options: Options = Options(), sources: Sources | None = None,
                 export: bool = True, clock: Clock = _untimed, shared: Shared | None = None,
                 keys: bool = True, correctives: bool = True, lean: bool = False) -> Result:
    """compile_source on a user's file, read once (E301, E302, E008 when it cannot be)."""
    return compile_source(read_text(path), str(path), options, sources, export, clock, shared, keys=keys,
                          correctives=correctives, lean=lean)
