"""Each facial rule's apex on the built-in face: the scheduled weights and their landmarks.

A development tool shared by the face tests (tests/test_faces.py) and the contact sheet
(tools/sheet.py), not part of azeec's pipeline. A rule is compiled on a sign
(`RULE(hot())`), its timeline sampled, and the apex taken where the face is strongest and
holds still; the weights there include the correctives (products of their AUs' curves).

    from tools.faces import rule_apex
    apex = rule_apex("with-worry")        # Apex(rule, time, weights, meaning)
    Face.load().measure(apex.weights)     # landmark displacements, mm
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

SIGN = "hot"
SAMPLES = 801


@dataclass(frozen=True)
class Apex:
    rule: str
    time: float
    weights: dict[str, float]      # every scheduled curve at the apex, correctives included
    meaning: str                   # the rule's one-line description

    def aus(self) -> dict[str, float]:
        """The AU morphs alone (the rule's own weights, after combination)."""
        return {m: w for m, w in self.weights.items() if "+" not in m}


@functools.cache
def library():
    from azeec.data.library import load_library

    return load_library()


def facial_rules(lib=None) -> list[str]:
    """The rules of templates/facial.azee, in file order, aliases left out (the library marks them)."""
    lib = lib or library()
    return [name for name, rule in lib.rules.items() if rule.group == "facial" and rule.alias_of is None]


def meaning(rule: str, lib=None) -> str:
    doc = (lib or library()).rules[rule].doc.strip()
    first = doc.split(". ")[0].split(";")[0].rstrip(".")
    return first


def apex_index(values: np.ndarray) -> int:
    """The sample of the apex in a (samples, morphs) array of AU weights: the strongest face
    that holds still; among equals the most contrasted one (with-chaos: one eye closed, not
    both half-way through a change of turn), in the middle of its plateau."""
    n = len(values)
    total = values.sum(axis=1)
    still = np.zeros(n, bool)
    still[4:-4] = np.abs(total[8:] - total[:-8]) < 1e-4
    candidates = np.flatnonzero(still & (total > 0.02))
    if len(candidates) == 0:
        candidates = np.arange(n)
    best = candidates[total[candidates] >= total[candidates].max() - 1e-4]
    contrast = (values ** 2).sum(axis=1)
    first = last = int(best[np.argmax(contrast[best])])
    while (last + 1 < n and still[last + 1] and abs(total[last + 1] - total[first]) < 1e-4
           and abs(contrast[last + 1] - contrast[first]) < 1e-4):
        last += 1
    return (first + last) // 2


@functools.cache
def rule_apex(rule: str, sign: str = SIGN) -> Apex:
    from azeec.compiler import compile_source

    result = compile_source(f"{rule}({sign}())", f"<apex:{rule}>", export=False)
    timeline = result.timeline
    names = list(timeline.curves)
    times = np.linspace(0.0, result.score.duration, SAMPLES)
    values = np.stack([timeline.curves[m].value(times) for m in names], axis=1)
    aus = [j for j, m in enumerate(names) if not hasattr(timeline.curves[m], "factors")]
    i = apex_index(values[:, aus])
    weights = {m: float(values[i, j]) for j, m in enumerate(names) if values[i, j] > 1e-6}
    return Apex(rule, float(times[i]), weights, meaning(rule))


# Head and gaze: the file's own animation, weights and joint rotations, at the apex.

POSE_SAMPLES = 401
# Structural rules on the arguments they need; every other rule as RULE(sign()).
STRUCTURAL = {"about-ref": "about-ref({sign}(), loc: ^Rssp)",
              "about-point": "about-point(^Rssp, {sign}())",
              "landmark-in-place": "landmark-in-place({sign}(), ^Rssp)",
              "instance-of": "instance-of(cat: pays(), elt: {sign}())",
              "side-info": "side-info(focus: argent(), info: {sign}())",
              "in-context": "in-context(context: argent(), sig: {sign}())"}


@dataclass(frozen=True)
class Pose:
    """A compiled file's posture at one time: what a player shows."""
    rule: str
    source: str
    time: float
    weights: dict[str, float]                  # morph weights (file order, non-zero)
    rotations: dict[str, tuple]                # joint node -> local rotation (x, y, z, w)
    angles: dict[str, float]                   # scheduled channel -> degrees (head.yaw, ...)
    turned: dict[str, float]                   # joint node -> degrees from its rest rotation


def _slerp(a: np.ndarray, b: np.ndarray, u: float) -> np.ndarray:
    d = float(np.dot(a, b))
    if d < 0:
        b, d = -b, -d
    if d > 1 - 1e-9:
        q = a + u * (b - a)
    else:
        th = np.arccos(d)
        q = (np.sin((1 - u) * th) * a + np.sin(u * th) * b) / np.sin(th)
    return q / np.linalg.norm(q)


def file_rotations(doc, blob: bytes, t: float) -> dict[int, np.ndarray]:
    """Each rotation-animated node's rotation at t, LINEAR (slerp) as glTF plays it."""
    from azeec.dev.inspect import accessor_array

    anim = doc.animations[-1]
    out = {}
    for channel in anim.channels:
        if channel.target.path != "rotation":
            continue
        sampler = anim.samplers[channel.sampler]
        times = accessor_array(doc, blob, sampler.input)[:, 0]
        values = accessor_array(doc, blob, sampler.output)
        if t <= times[0] or len(times) == 1:
            q = values[0]
        elif t >= times[-1]:
            q = values[-1]
        else:
            i = int(np.searchsorted(times, t, side="right") - 1)
            q = _slerp(values[i], values[i + 1], (t - times[i]) / (times[i + 1] - times[i]))
        out[channel.target.node] = q / np.linalg.norm(q)
    return out


def pose_source(rule: str, sign: str = SIGN) -> str:
    return STRUCTURAL.get(rule, "{rule}({sign}())").format(rule=rule, sign=sign)


@functools.cache
def rule_pose(rule: str, sign: str = SIGN) -> Pose:
    """The rule compiled to a .glb and its animation sampled where the head and eyes (and the
    face) are strongest and hold still: apex_index over the joints' turns from rest, or over
    the morphs where no joint turns."""
    from azeec.compiler import compile_source
    from azeec.dev.inspect import read_glb, weight_tracks
    from azeec.pipeline.joints import angle_between

    source = pose_source(rule, sign)
    result = compile_source(source, f"<pose:{rule}>")
    doc, blob = read_glb(result.glb)
    tracks = weight_tracks(doc, blob, len(doc.animations) - 1)
    rest = {i: np.array(n.rotation or [0.0, 0.0, 0.0, 1.0]) for i, n in enumerate(doc.nodes)}
    times = np.linspace(0.0, result.score.duration, POSE_SAMPLES)

    def sample(t):
        w = {k: v for tr in tracks for k, v in tr.weights(t).items()}
        r = file_rotations(doc, blob, t)
        turn = {i: float(angle_between(rest[i], q)) for i, q in r.items()}
        return w, r, turn

    samples = [sample(t) for t in times]
    morphs = sorted({k for w, _, _ in samples for k in w if "+" not in k})
    nodes = sorted({i for _, r, _ in samples for i in r})
    turns = np.array([[turn.get(n, 0.0) for n in nodes] for _, _, turn in samples]).reshape(len(times), -1)
    if turns.size and turns.max() > 0.5:        # the head and eyes' apex (a nod never holds still)
        i = apex_index(turns / 30.0)
    else:
        faces = np.array([[w.get(k, 0.0) for k in morphs] for w, _, _ in samples]).reshape(len(times), -1)
        i = apex_index(faces) if faces.size else 0
    w, r, turn = samples[i]
    t = float(times[i])
    angles = {c: float(curve.value(np.array([t]))[0]) for c, curve in result.timeline.joints.items()}
    names = {k: doc.nodes[k].name for k in r}
    return Pose(rule, source, t, {k: v for k, v in w.items() if v > 1e-6},
                {names[k]: tuple(map(float, q)) for k, q in r.items()}, angles,
                {names[k]: d for k, d in turn.items()})


def head_and_gaze_rules(lib=None, sign: str = SIGN) -> list[str]:
    """The rules whose compiled file turns a joint at its apex, in library order."""
    lib = lib or library()
    out = []
    for name, rule in lib.rules.items():
        if rule.alias_of is not None:
            continue
        try:
            pose = rule_pose(name, sign)
        except Exception:          # rules that need other arguments than one sign
            continue
        if any(d > 0.5 for d in pose.turned.values()):
            out.append(name)
    return out
