"""Traceability: the score and every morph's keys as JSON, each traced to the
rule and source position that produced it (`azeec compile --emit-score`).

Fields are only ever added, never renamed: `azeec view`'s page and users' scripts read them."""
from __future__ import annotations

import heapq
import json

from azeec import __version__
from azeec.pipeline.joints import load_joints


def _r(x: float) -> float:
    return round(float(x), 6)


def score_json(result, sources=None) -> str:
    return _layout(score_doc(result, sources), 0) + "\n"


_compact = json.JSONEncoder(ensure_ascii=False, allow_nan=False, separators=(", ", ": ")).encode
LAYOUT_DEPTH = 4   # levels laid out one item a line; deeper values (a key, a block's morph) on one line


def _layout(value, level: int) -> str:
    """JSON with the outer levels indented and each innermost object on one line:
    readable, and written by json's C encoder (the indenting one is pure Python,
    ten times slower on a long utterance's keys)."""
    if level >= LAYOUT_DEPTH or not isinstance(value, (dict, list)) or not value:
        return _compact(value)
    pad, inner = " " * level, " " * (level + 1)
    if isinstance(value, dict):
        items = [f"{inner}{_compact(str(k))}: {_layout(v, level + 1)}" for k, v in value.items()]
        return "{\n" + ",\n".join(items) + f"\n{pad}}}"
    return "[\n" + ",\n".join(f"{inner}{_layout(v, level + 1)}" for v in value) + f"\n{pad}]"


def _under_way(sources, times: list[float]):
    """For each of the sorted key times, the indices of the sources under way then
    (start <= t <= end), in one sweep: sources enter by start and leave by end."""
    by_start = sorted(range(len(sources)), key=lambda i: sources[i].envelope.start)
    ends: list[tuple[float, int]] = []
    active: set[int] = set()
    n = 0
    for t in times:
        while n < len(by_start) and sources[by_start[n]].envelope.start <= t:
            i = by_start[n]
            active.add(i)
            heapq.heappush(ends, (sources[i].envelope.end, i))
            n += 1
        while ends and ends[0][0] < t:
            active.discard(heapq.heappop(ends)[1])
        yield sorted(active)


def score_doc(result, sources=None) -> dict:
    """The document score_json writes. With the run's Sources, blocks also carry their
    source lines and diagnostics their terminal rendering."""
    from azeec.base.diagnostics.render import render
    from azeec.data.morphset import load_morphset

    score, timeline, keys = result.score, result.timeline, result.keyframes
    morphset = load_morphset()
    index = {id(b): i for i, b in enumerate(score.blocks)}
    apex = {id(m.block): (m.apex_start, m.apex_end) for m in timeline.motions if m.ramps}

    channels = load_joints().channels

    def region(morph: str) -> dict:
        if morph in channels:           # a head, neck or eye turn
            return {"region": "eyes" if channels[morph].bone == "eye" else "head"}
        known = morph in morphset.ids
        return {"region": morphset.get(morph).region} if known else {}

    def line(span) -> dict:
        text = sources.line(span.file, span.line) if sources is not None else None
        return {} if text is None else {"text": text}

    blocks = [{
        "label": b.label, "kind": b.kind, "rule": b.rule, "start": _r(b.start), "end": _r(b.end),
        "origin": str(b.origin), "defined_at": str(b.defined_at), "path": list(b.path),
        "motion": b.motion.template,
        "morphs": [{"morph": m.morph, "weight": m.weight, "written": m.written, "at": str(m.span),
                    **region(m.morph)} for m in b.morphs],
        **({"manual": [c.as_json() for c in b.manual]} if b.manual else {}),
        **({"placement": b.placement} if b.placement else {}),
        "utterance": b.utterance,
        **({"apex": [_r(t) for t in apex[id(b)]]} if id(b) in apex else {}),
        **({"origin_line": t} if (t := line(b.origin).get("text")) is not None else {}),
        **({"defined_line": t} if (t := line(b.defined_at).get("text")) is not None else {}),
    } for b in score.blocks]
    morphs = {}
    for j, morph in enumerate(keys.morphs):
        curve = timeline.curves[morph]
        sources_ = tuple(curve.sources())
        rows = []
        times = keys.times.tolist()
        values, ins, outs = (keys.row(j, part) for part in ("values", "in_tangents", "out_tangents"))
        for k, (t, active) in enumerate(zip(times, _under_way(sources_, times))):
            row = {"t": _r(t), "value": _r(values[k])}
            if keys.interpolation == "CUBICSPLINE":
                row["in"], row["out"] = _r(ins[k]), _r(outs[k])
            row["from"] = active
            rows.append(row)
        factors = getattr(curve, "factors", None)       # a corrective: the product of its AUs
        of = [f.morph for f in factors for _ in range(len(f.own) + len(f.borrowed))] if factors else []
        # which sources come through an antagonist: each curve's borrowed follow its own
        borrowed = ([i >= len(f.own) for f in factors for i in range(len(f.own) + len(f.borrowed))] if factors
                    else [i >= len(curve.own) for i in range(len(sources_))])
        morphs[morph] = {
            "policy": curve.policy,
            **({"product_of": [f.morph for f in factors]} if factors else {}),
            "sources": [{"rule": c.rule, "origin": c.origin, "block": c.block, "weight": c.weight,
                         "start": _r(c.envelope.start), "end": _r(c.envelope.end),
                         **({"morph": of[i]} if factors else {}),
                         **({"via_antagonist": True} if borrowed[i] else {})}
                        for i, c in enumerate(sources_)],
            "keys": rows,
            "range": [curve.low, curve.high],
            **region(morph),
        }
    joints = {}
    for channel, curve in timeline.joints.items():
        bone, axis = _bone_axis(channel)
        keyed = result.rotations.get(bone) if getattr(result, "rotations", None) else None
        joints[channel] = {
            "policy": curve.policy, "unit": "degree",
            "sources": [{"rule": c.rule, "origin": c.origin, "block": c.block, "weight": c.weight,
                         "start": _r(c.envelope.start), "end": _r(c.envelope.end)} for c in curve.own],
            "keys": [{"t": _r(t), "value": _r(v)} for t, v in zip(keyed.times, keyed.angles[axis])] if keyed else [],
        }
    return {
        "generator": f"azeec {__version__}",
        "source": result.module.file,
        "duration": _r(score.duration),
        "interpolation": keys.interpolation,
        "blocks": blocks,
        "links": [list(pair) for pair in timeline.links],
        "morphs": morphs,
        **({"joints": joints} if joints else {}),
        "diagnostics": [{"code": d.code, "severity": d.severity.value, "message": d.message,
                         "at": str(d.span) if d.span else None,
                         **({"related": [{"what": w, "at": str(s)} for w, s in d.related]} if d.related else {}),
                         **({"hint": d.hint} if d.hint else {}),
                         **({"rendered": render(d, sources)} if sources is not None else {})}
                        for d in result.diagnostics],
        "utterances": [[_r(a), _r(b)] for a, b in score.utterances],
        "intermediates": _intermediates(timeline, index),
    }


def _intermediates(timeline, index: dict[int, int]) -> list[dict]:
    """The intermediate blocks as the ramps show them: a face block whose onset starts
    before the block does was linked from the blocks whose offsets run to its apex."""
    found = []
    for second in timeline.motions:
        early = [ramps[0].t0 for ramps in second.ramps.values() if ramps and ramps[0].t0 < second.start]
        if not early:
            continue
        firsts = [index[id(m.block)] for m in timeline.motions
                  if m is not second and m.ramps and m.block.utterance == second.block.utterance
                  and m.end <= second.start + 1e-9
                  and any(r[-1].t1 == second.apex_start > m.end for r in m.ramps.values())]
        found.append({"from": sorted(firsts), "to": index[id(second.block)],
                      "start": _r(min(early)), "end": _r(second.apex_start)})
    return sorted(found, key=lambda i: (i["start"], i["to"]))


def _bone_axis(channel: str) -> tuple[str, str]:
    spec = load_joints().channels[channel]
    return spec.bone, spec.axis
