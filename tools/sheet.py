"""Contact sheets of the facial rules: each rule's apex on the built-in avatar.

The seed's Table 1.4 without the corpus stills. Every facial rule is compiled on a sign
(`RULE(hot())`), its scheduled weights are taken at the apex, correctives included
(tools/faces.py, as tests/test_faces.py measures them), and the bust is rendered with
azeec/dev/render.py (moderngl, EGL).

Writes ``out/sheet/RULE.png`` (three tiles: neutral, apex front, apex three-quarter, under
a header with the rule, its meaning and its strongest weights), ``out/sheet/overview.png``
(every rule's apex, front, labelled) and ``out/sheet/head-and-gaze.png``: every rule whose
compiled file turns the head, neck or eyes, at that turn's apex, front and three-quarter,
posed from the file's own animation (weights and joint rotations, tools/faces.py rule_pose)
by the renderer's skinning.

Run:  .venv/bin/python tools/sheet.py [--out DIR] [--rules a,b,...] [--sign GLOSS] [--tile PX]
"""
from __future__ import annotations

import argparse
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if __package__ in (None, ""):
    sys.path.insert(0, str(ROOT))

TILE = 512
COLUMNS = 6
FRONT = {"target": (0.0, -0.03, 0.02), "distance": 0.3, "yaw": 0.0}
THREE_QUARTER = {"target": (0.045, -0.03, 0.0), "distance": 0.36, "yaw": 35.0}
# Wider, so that a turned or leaning head stays in the tile and the neck shows.
HEAD_FRONT = {"target": (0.0, -0.05, 0.0), "distance": 0.5, "yaw": 0.0}
HEAD_THREE_QUARTER = {"target": (0.03, -0.05, 0.0), "distance": 0.55, "yaw": 35.0}
HEAD_COLUMNS = 2               # rules per row, each two tiles


def _font(size: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:          # Pillow < 10.1: one small bitmap font
        return ImageFont.load_default()


def strongest(weights: dict[str, float], top: int = 6) -> str:
    ranked = sorted(weights.items(), key=lambda kv: -kv[1])[:top]
    return "  ".join(f"{m} {w:.2f}" for m, w in ranked)


def header(width: int, lines: list[tuple[str, int]], background=(255, 255, 255), height: int = 0):
    """A white band with lines of text, each (text, font size), wrapped to the width; at
    least `height` pixels high."""
    from PIL import Image, ImageDraw

    wrapped = []
    for text, size in lines:
        chars = max(20, int(width / (0.55 * size)))
        wrapped += [(part, size) for part in textwrap.wrap(text, chars) or [""]]
    height = max(height, 12 + sum(int(size * 1.3) for _, size in wrapped))
    band = Image.new("RGB", (width, height), background)
    draw = ImageDraw.Draw(band)
    y = 6
    for text, size in wrapped:
        draw.text((10, y), text, fill=(0, 0, 0), font=_font(size))
        y += int(size * 1.3)
    return band


def stack(*images, background=(255, 255, 255)):
    from PIL import Image

    out = Image.new("RGB", (max(i.width for i in images), sum(i.height for i in images)), background)
    y = 0
    for im in images:
        out.paste(im, (0, y))
        y += im.height
    return out


def row(images, captions, size: int, background=(255, 255, 255)):
    from PIL import Image, ImageDraw

    out = Image.new("RGB", (size * len(images), size + 30), background)
    draw = ImageDraw.Draw(out)
    for k, (im, caption) in enumerate(zip(images, captions)):
        out.paste(im, (k * size, 30))
        draw.text((k * size + 10, 6), caption, fill=(90, 90, 90), font=_font(18))
    return out


def angles_text(angles: dict[str, float]) -> str:
    """`head.yaw +24.5  head.pitch -7.5` (degrees; yaw > 0 left, pitch > 0 up, roll > 0 left)."""
    return "  ".join(f"{c} {v:+.1f}" for c, v in angles.items() if abs(v) >= 0.05) or "rest"


def head_and_gaze(model, rules: list[str], sign: str, tile: int):
    """One page: each rule's head and gaze apex, front and three-quarter, labelled."""
    from PIL import Image

    from azeec.dev import render
    from tools.faces import rule_pose

    size = (tile, tile)
    cells = [("neutral", "the bust at rest", "", {}, {})]
    for rule in rules:
        pose = rule_pose(rule, sign)
        unknown = set(pose.weights) - set(model.target_names)
        if unknown:
            raise SystemExit(f"{rule}: the file animates morphs the bust lacks: {sorted(unknown)}")
        cells.append((rule, pose.source, f"apex {pose.time:.2f} s: {angles_text(pose.angles)}",
                      pose.weights, pose.rotations))
        print(f"{rule:24} apex {pose.time:5.2f} s  {angles_text(pose.angles)}")
    bands = [header(2 * tile, [(r, 30), (src, 18), (ang, 20)]) for r, src, ang, _, _ in cells]
    band = max(b.height for b in bands)
    images = []
    for (rule, src, ang, weights, rotations), _ in zip(cells, bands):
        views = [render.render_face(model, weights, size, v, rotations=rotations)
                 for v in (HEAD_FRONT, HEAD_THREE_QUARTER)]
        images.append(stack(header(2 * tile, [(rule, 30), (src, 18), (ang, 20)], height=band),
                            row(views, ["front", "three-quarter"], tile)))
    cell_w, cell_h = images[0].width, images[0].height
    rows = (len(images) + HEAD_COLUMNS - 1) // HEAD_COLUMNS
    page = Image.new("RGB", (HEAD_COLUMNS * cell_w, rows * cell_h), (255, 255, 255))
    for i, im in enumerate(images):
        page.paste(im, ((i % HEAD_COLUMNS) * cell_w, (i // HEAD_COLUMNS) * cell_h))
    return page


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "sheet")
    ap.add_argument("--rules", help="comma-separated rules (default: every facial rule)")
    ap.add_argument("--sign", default="hot", help="the sign each rule modifies (default: hot)")
    ap.add_argument("--tile", type=int, default=TILE, help=f"tile size in pixels (default {TILE})")
    args = ap.parse_args(argv)

    from PIL import Image

    from azeec.dev import render
    from tools.avatar.landmarks import GLB
    from tools.faces import facial_rules, head_and_gaze_rules, rule_apex

    rules = args.rules.split(",") if args.rules else facial_rules()
    size = (args.tile, args.tile)
    model = render.load_model(GLB)
    args.out.mkdir(parents=True, exist_ok=True)
    neutral = render.render_face(model, {}, size, FRONT)
    overview = []
    for rule in rules:
        apex = rule_apex(rule, args.sign)
        front = render.render_face(model, apex.weights, size, FRONT)
        side = render.render_face(model, apex.weights, size, THREE_QUARTER)
        top = header(3 * args.tile, [(rule, 34), (apex.meaning, 22),
                                     (f"apex {apex.time:.2f} s on {args.sign}: {strongest(apex.weights)}", 18)])
        sheet = stack(top, row([neutral, front, side], ["neutral", "apex, front", "apex, three-quarter"], args.tile))
        sheet.save(args.out / f"{rule}.png")
        overview.append((rule, apex.meaning, front))
        print(f"{rule:24} apex {apex.time:5.2f} s  {strongest(apex.weights, 12)}")
    columns = min(COLUMNS, len(overview))
    band = max(header(args.tile, [(rule, 26), (meaning, 18)]).height for rule, meaning, _ in overview)
    cells = [stack(header(args.tile, [(rule, 26), (meaning, 18)], height=band), front)
             for rule, meaning, front in overview]
    cell_h = band + args.tile
    rows = (len(cells) + columns - 1) // columns
    page = Image.new("RGB", (columns * args.tile, rows * cell_h), (255, 255, 255))
    for i, cell in enumerate(cells):
        page.paste(cell, ((i % columns) * args.tile, (i // columns) * cell_h))
    path = args.out / "overview.png"
    page.save(path)
    print(path)
    turning = [r for r in head_and_gaze_rules(sign=args.sign) if not args.rules or r in rules]
    if turning:
        path = args.out / "head-and-gaze.png"
        head_and_gaze(model, turning, args.sign, args.tile).save(path)
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
