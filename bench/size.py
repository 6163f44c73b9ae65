"""Output size: the avatar's bytes and the animation's bytes per second of signing (issue 7, item 3).

Animation bytes = output .glb size minus the built-in avatar's .glb size (so the JSON of the
accessors, samplers and channels counts too); the binary part alone (the bufferViews azeec adds)
is shown beside it. Per second = over score.duration (the utterance, rests included); also shown per second of the
utterances alone (score.utterances, rests excluded).
CUBICSPLINE (the default) against `--sample 30`, on a one-sign utterance and on a longer
generated utterance using every facial rule.

    .venv/bin/python bench/size.py [--n 26]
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


def glb_json(data: bytes) -> dict:
    length = struct.unpack_from("<I", data, 12)[0]
    return json.loads(data[20:20 + length])


def measure(text: str, file: str, sample: float | None) -> dict:
    from azeec.avatar import builtin_avatar_bytes
    from azeec.compiler import Options, compile_source
    avatar = builtin_avatar_bytes()
    result = compile_source(text, file, Options(sample_fps=sample))
    out, base = glb_json(result.glb), glb_json(avatar)
    new_views = out.get("bufferViews", [])[len(base.get("bufferViews", [])):]
    animation = len(result.glb) - len(avatar)
    duration = result.score.duration
    signing = sum(b - a for a, b in result.score.utterances) or duration
    return dict(mode=f"--sample {sample:g}" if sample else "CUBICSPLINE", duration_s=duration,
                keys=int(result.keyframes.count), morphs=len(result.keyframes.morphs), glb_bytes=len(result.glb),
                animation_bytes=animation, animation_binary_bytes=sum(v["byteLength"] for v in new_views),
                signing_s=signing, bytes_per_s=animation / duration, bytes_per_signing_s=animation / signing, sparse_outputs=sum(
                    1 for a in out["accessors"][len(base["accessors"]):] if "sparse" in a))


def run(n: int | None = None) -> dict:
    from azeec.avatar import builtin_avatar_bytes
    rules = facial_rules()
    n = n or len(rules)
    long_text = generate(n, rules)
    cases = {"one sign: " + ONE_SIGN.strip(): ONE_SIGN, f"{n} applications of {len(rules)} facial rules": long_text}
    rows = []
    for label, text in cases.items():
        for sample in (None, 30.0):
            rows.append(dict(case=label, **measure(text, "size.azee", sample)))
    cubic_long = [r for r in rows if r["mode"] == "CUBICSPLINE"][-1]
    return dict(machine=machine(), avatar_bytes=len(builtin_avatar_bytes()), rows=rows, target_bytes_per_s=TARGET_BYTES_PER_S,
                judged_on=cubic_long["case"], bytes_per_s=cubic_long["bytes_per_s"],
                pass_=cubic_long["bytes_per_s"] <= TARGET_BYTES_PER_S)


def table(d: dict) -> str:
    lines = [f"output size: built-in avatar {d['avatar_bytes']:,} bytes",
             f"  {'case':44} {'mode':12} {'dur':>7} {'keys':>6} {'morphs':>6} {'anim B':>9} {'bin B':>9} {'B/s':>8} {'B/s excl. rests':>15}"]
    for r in d["rows"]:
        lines.append(f"  {r['case'][:44]:44} {r['mode']:12} {r['duration_s']:>6.2f}s {r['keys']:>6} {r['morphs']:>6} "
                     f"{r['animation_bytes']:>9,} {r['animation_binary_bytes']:>9,} {r['bytes_per_s']:>8,.0f} {r['bytes_per_signing_s']:>15,.0f}")
    lines.append(f"  CUBICSPLINE, {d['judged_on']}: {d['bytes_per_s']:,.0f} B/s (target <= {TARGET_BYTES_PER_S:,}): "
                 f"{'PASS' if d['pass_'] else 'MISS'}")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, help="rule applications in the long utterance (default: one per rule)")
    d = run(ap.parse_args().n)
    print(table(d))
    print(f"wrote {save('size', d)}")


if __name__ == "__main__":
    main()
