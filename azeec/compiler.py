"""The pipeline, stage by stage: parse -> resolve -> schedule -> keys -> export."""
from __future__ import annotations

import contextlib
import gc
from dataclasses import dataclass, field, replace
from pathlib import Path

from azeec.base.diagnostics import CompileError, Diagnostic, Sources


@dataclass(frozen=True)
class Options:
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


@dataclass
class Result:
    module: object = None
    score: object = None
    timeline: object = None
    keyframes: object = None
    rotations: dict = field(default_factory=dict)   # bone -> keys.RotationKeys (head, neck, eye)
    glb: bytes | None = None
    diagnostics: list[Diagnostic] = field(default_factory=list)


@contextlib.contextmanager
def _collector_paused():
    """A compile allocates hundreds of thousands of small objects that reference counting
    frees and that form no cycles; the cyclic collector would only rescan them, over and
    over (15 % of a 10,000-rule compile). It is paused for the compile and resumed after."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        # What the compile keeps goes straight to the oldest generation (freeze, then
        # unfreeze), so resuming the collector does not start by rescanning all of it.
        gc.freeze()
        gc.unfreeze()
        if was_enabled:
            gc.enable()


def compile_source(text: str, file: str, options: Options = Options(), sources: Sources | None = None,
                   export: bool = True) -> Result:
    """Run the pipeline; raises CompileError with every error found."""
    with _collector_paused():
        return _compile(text, file, options, sources, export)


def _compile(text: str, file: str, options: Options, sources: Sources | None, export: bool) -> Result:
    from azeec.data.library import load_library
    from azeec.data.morphset import load_morphset
    from azeec.language.parse import parse
    from azeec.pipeline.resolve import resolve

    sources = sources if sources is not None else Sources()
    sources.add(file, text)
    result = Result()
    try:
        library = load_library(list(options.lexicons), list(options.rules))
    except CompileError as exc:   # quote the user's lexicon/rules lines under their errors, as they were read
        from azeec.base.limits import text_read
        for path in (*options.lexicons, *options.rules):
            if any(d.span and d.span.file == str(path) for d in exc.diagnostics) and text_read(path) is not None:
                sources.add(str(path), text_read(path))
        raise
    if options.combine is not None:
        from azeec.data.library import set_combine
        from azeec.base.limits import MAX_PROFILE_BYTES, read_text
        set_combine(library, read_text(options.combine, "combination file", MAX_PROFILE_BYTES), str(options.combine))
    for name, body in library.sources.items():
        sources.add(name, body)
    morphset = load_morphset()
    result.diagnostics += library.diagnostics
    result.module = parse(text, file, options.notation)
    if not result.module.utterances:
        from azeec.base.diagnostics import Span, error
        raise CompileError(error("E013", "nothing to animate: the file holds no utterance" +
                                 (" (only comments)" if text.strip() else " (it is empty)"), Span(file, 1, 1),
                                 hint="write an utterance, such as big-threatening(hot())"))
    result.score = resolve(result.module, library, morphset, {file}, rest=options.rest)
    result.diagnostics += result.score.diagnostics
    if options.blinks:
        from azeec.pipeline.blinks import with_blinks
        result.score = with_blinks(result.score, [u.span for u in result.module.utterances])

    from azeec.pipeline.joint_keys import bone_keys
    from azeec.pipeline.keys import KeyOptions, place_keys
    from azeec.pipeline.schedule import DEFAULT_COMBINE, schedule

    combine_file = str(options.combine) if options.combine is not None else DEFAULT_COMBINE
    result.timeline = schedule(result.score, library, morphset, options.link_gap, combine_file)
    result.diagnostics += result.timeline.diagnostics

    key_options = KeyOptions(options.interpolation, options.sample_fps)

    def keys_of(timeline):
        return place_keys(timeline, key_options)
    if options.sample_fps:
        _sampling_within_budget(result.timeline, options.sample_fps)
    result.keyframes = keys_of(result.timeline)
    result.rotations = bone_keys(result.timeline, key_options)
    if export:
        from azeec.gltf.avatar import load_avatar
        from azeec.gltf.export import bind, export_glb, overflow_warnings, with_eye_looks
        from azeec.pipeline.joints import eye_morph_curves, find_rig, local_rotations, missing_bone_warnings

        avatar = load_avatar(options.avatar)
        curves = result.timeline.curves

        def uses(morph: str) -> list[str]:     # asked only for a morph the avatar lacks
            return list(dict.fromkeys(f"{c.rule} ({c.origin})" for c in curves[morph].sources()))
        found = find_rig(avatar.gltf, options.profile_file)
        keyframes = result.keyframes
        if not found.bones.get("eye"):          # eyes by ARKit eyeLook* morphs, where there are any
            looks = eye_morph_curves(result.timeline, [n for t in avatar.targets for n in t.names])
            if looks:
                found = replace(found, bones={**found.bones, "eye": ()})     # turned by morphs: no W304
                both = replace(result.timeline, curves={**curves, **looks})
                keyframes = keys_of(both)
        bindings, problems = bind(avatar, keyframes, options.profile, options.profile_file, uses,
                                  known=result.keyframes.morphs)
        if keyframes is not result.keyframes:
            bindings = with_eye_looks(avatar, keyframes, bindings, len(result.keyframes.morphs))
            result.keyframes, result.timeline = keyframes, both     # traced like the morphs
        result.diagnostics += problems
        result.diagnostics += overflow_warnings(avatar, result.keyframes, bindings)
        turned = [(j.node, keys.times, local_rotations(j, keys.angles, found.facing))
                  for bone, keys in result.rotations.items() for j in found.bones.get(bone, ())]
        result.diagnostics += missing_bone_warnings(avatar.source, found, result.timeline)
        result.glb = export_glb(avatar, result.keyframes, bindings, options.animation_name, turned)
    return result


def _sampling_within_budget(timeline, fps: float) -> None:
    """E116 before --sample builds its keys: a row of samples per moving morph."""
    from azeec.base.diagnostics import error
    from azeec.base.limits import MAX_SAMPLES

    samples = (timeline.duration * fps + 2) * max(1, len(timeline.curves))
    if samples > MAX_SAMPLES:
        raise CompileError(error(
            "E116", f"--sample {fps:g} over {timeline.duration:g} s of {len(timeline.curves)} morphs would make "
            f"{samples:,.0f} samples, more than {MAX_SAMPLES:,}",
            hint="sample fewer frames per second, or leave out --sample (exact CUBICSPLINE curves)"))


def compile_file(path: Path, options: Options = Options(), sources: Sources | None = None,
                 export: bool = True) -> Result:
    from azeec.base.limits import read_text
    text = read_text(path)
    return compile_source(text, str(path), options, sources, export)
