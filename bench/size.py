"""Output size: the avatar's bytes, and the animation's keys and bytes per second of signing,
in each output mode (issue 7, item 3; issue 13, item 1).

Animation bytes = output .glb size minus the built-in avatar's .glb size (so the JSON of the
accessors, samplers and channels counts too); the binary part alone (the bufferViews azeec adds)
is shown beside it. Per second of signing = over the utterances alone (score.utterances, the
rests excluded), the figure the budget is set on; per second of the whole score (rests
included) beside it. Modes: the default (adaptive LINEAR keys within 5e-4), `--interpolation
cubic` (CUBICSPLINE) and `--sample 30`, on a one-sign utterance, on one application of every
facial rule, and on 1,000 applications.

    .venv/bin/python bench/size.py [--n 1000]
"""
from __future__ import annotations

import argparse
import json
import struct
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _pipeline import ONE_SIGN, facial_rules, generate, machine, save  # noqa: E402

TARGET_BYTES_PER_S = 4096
MODES = {"default (LINEAR, adaptive)": {}, "--interpolation cubic": {"interpolation": "cubic"},
         "--sample 30": {"sample_fps": 30.0}}


def glb_json(data: bytes) -> dict:
    length = struct.unpack_from("<I", data, 12)[0]
    return json.loads(data[20:20 + length])


def measure(text: str, file: str, mode: str) -> dict:
    from azeec.gltf.avatar import builtin_avatar_bytes
    from azeec.compiler import Options, compile_source
    avatar = builtin_avatar_bytes()
    result = compile_source(text, file, Options(**MODES[mode]))
    out, base = glb_json(result.glb), glb_json(avatar)
    new_views = out.get("bufferViews", [])[len(base.get("bufferViews", [])):]
    animation = len(result.glb) - len(avatar)
    duration = result.score.duration
    signing = sum(b - a for a, b in result.score.utterances) or duration
    keys = int(result.keyframes.count)
    return dict(mode=mode, duration_s=duration, signing_s=signing, keys=keys, morphs=len(result.keyframes.morphs),
                glb_bytes=len(result.glb), animation_bytes=animation,
                animation_binary_bytes=sum(v["byteLength"] for v in new_views),
                keys_per_signing_s=keys / signing, keys_per_s=keys / duration,
                bytes_per_signing_s=animation / signing, bytes_per_s=animation / duration,
                sparse_outputs=sum(1 for a in out["accessors"][len(base["accessors"]):] if "sparse" in a))


def run(n: int = 1000) -> dict:
    from azeec.gltf.avatar import builtin_avatar_bytes
    rules = facial_rules()
    cases = {"one sign: " + ONE_SIGN.strip(): ONE_SIGN,
             f"every facial rule once ({len(rules)})": generate(len(rules), rules),
             f"{n} facial-rule applications": generate(n, rules)}
    rows = [dict(case=label, **measure(text, "size.azee", mode)) for label, text in cases.items() for mode in MODES]
    judged = [r for r in rows if r["case"] == list(cases)[-1] and r["mode"] == list(MODES)[0]][0]
    return dict(machine=machine(), avatar_bytes=len(builtin_avatar_bytes()), rows=rows,
                target_bytes_per_s=TARGET_BYTES_PER_S, judged_on=f"{judged['case']}, {judged['mode']}",
                bytes_per_s=judged["bytes_per_signing_s"], pass_=judged["bytes_per_signing_s"] <= TARGET_BYTES_PER_S)


def table(d: dict) -> str:
    lines = [f"output size: built-in avatar {d['avatar_bytes']:,} bytes",
             f"  {'case':34} {'mode':27} {'signing':>8} {'keys':>7} {'keys/s':>7} {'anim B':>11} {'bin B':>11} "
             f"{'B/s':>7} {'B/s incl. rests':>15}"]
    for r in d["rows"]:
        lines.append(f"  {r['case'][:34]:34} {r['mode']:27} {r['signing_s']:>7.1f}s {r['keys']:>7,} "
                     f"{r['keys_per_signing_s']:>7.1f} {r['animation_bytes']:>11,} {r['animation_binary_bytes']:>11,} "
                     f"{r['bytes_per_signing_s']:>7,.0f} {r['bytes_per_s']:>15,.0f}")
    lines.append(f"  {d['judged_on']}: {d['bytes_per_s']:,.0f} B per second of signing "
                 f"(target <= {TARGET_BYTES_PER_S:,}): {'PASS' if d['pass_'] else 'MISS'}")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000, help="rule applications in the long utterance (default 1000)")
    d = run(ap.parse_args().n)
    print(table(d))
    print(f"wrote {save('size', d)}")


if __name__ == "__main__":
    main()
