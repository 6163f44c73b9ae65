"""Contact sheet of the avatar's 94 morphs: each at weight 1 beside neutral.

Writes ``out/avatar-sheet/sheet-N.png`` (16 morphs a page) and one PNG per
morph in ``out/avatar-sheet/morphs/`` so a reviewer can check every action
unit at a glance.  Needs moderngl and pillow (`pip install moderngl pillow`).

Run:  .venv/bin/python -m tools.avatar.sheet [--glb FILE] [--out DIR]
"""
from __future__ import annotations

import argparse
import sys
import tomllib
from pathlib import Path

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from azeec import render  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
PER_PAGE = 16
COLUMNS = 4

# Views that show a morph best: profile for forward/backward motion, low for the tongue.
SIDE_VIEW = {"yaw": 55.0}
MOUTH_VIEW = {"target": (0.0, -0.07, 0.02), "distance": 0.25}
VIEWS = {"AU29": SIDE_VIEW, "AU18": SIDE_VIEW, "AU18_a": SIDE_VIEW, "AU21": {"target": (0.0, -0.1, 0.0),
         "distance": 0.5, "yaw": 35.0}, "AU31": {"yaw": 35.0}, "AU33": {"yaw": 35.0}, "AU34": {"yaw": 35.0},
         "AU35": {"yaw": 35.0}}


# The tongue shapes that stay inside a closed mouth are shown with the jaw dropped.
CONTEXT = {"tongue_back_up": {"AU26": 1.0}, "tongue_up": {"AU26": 1.0}, "tongue_wide": {"AU26": 1.0}}
FACE = {"target": (0.0, -0.03, 0.02), "distance": 0.3}


def view_for(morph: dict) -> dict:
    if morph["id"] in VIEWS:
        return VIEWS[morph["id"]]
    if morph["region"] == "tongue" or morph["id"] in ("AU28", "AU28_a", "AU28_bottom", "AU32", "AU37"):
        return MOUTH_VIEW
    return FACE


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--glb", type=Path, default=ROOT / "avatars" / "makehuman-bust.glb")
    ap.add_argument("--morphset", type=Path, default=ROOT / "morphsets" / "azee94.toml")
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "avatar-sheet")
    ap.add_argument("--size", type=int, nargs=2, default=(240, 280), metavar=("W", "H"))
    args = ap.parse_args(argv)

    with open(args.morphset, "rb") as f:
        morphs = tomllib.load(f)["morph"]
    model = render.load_model(args.glb)
    (args.out / "morphs").mkdir(parents=True, exist_ok=True)
    size = tuple(args.size)
    neutral: dict[str, object] = {}
    tiles = []
    for m in morphs:
        view, context = view_for(m), CONTEXT.get(m["id"], {})
        key = repr((sorted(view.items()), sorted(context.items())))
        if key not in neutral:
            neutral[key] = render.render_face(model, context, size, view)
        pair = render.contact_sheet([("neutral", neutral[key]), (f"{m['id']} = 1", render.render_face(
            model, {**context, m["id"]: 1.0}, size, view))], columns=2, label_height=0)
        pair.save(args.out / "morphs" / f"{m['id']}.png")
        note = " (with AU26 on both)" if context else ""
        tiles.append((f"{m['id']}: {m['name']}{note}", pair))
    for page in range(0, len(tiles), PER_PAGE):
        sheet = render.contact_sheet(tiles[page:page + PER_PAGE], columns=COLUMNS, label_height=22)
        path = args.out / f"sheet-{page // PER_PAGE + 1}.png"
        sheet.save(path)
        print(path)


if __name__ == "__main__":
    main()
