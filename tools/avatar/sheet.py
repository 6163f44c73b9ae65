"""Contact sheets of the avatar's morphs: each at weight 1 beside neutral, and each
corrective: neutral, the plain sum of its AUs, and the sum with the corrective.

Writes ``out/avatar-sheet/sheet-N.png`` (8 morphs a page), ``out/avatar-sheet/correctives.png``
and one PNG per morph in ``out/avatar-sheet/morphs/``, each face 512 px wide, labelled with
the morph, its name and its largest landmark displacements (tools/avatar/landmarks.py).
Needs moderngl and pillow (`pip install moderngl pillow`).

Run:  .venv/bin/python -m tools.avatar.sheet [--glb FILE] [--out DIR] [--only AU12,AU1+AU4]
"""
from __future__ import annotations

import argparse
import sys
import tomllib
from pathlib import Path

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from azeec.dev import render  # noqa: E402
from tools.avatar import landmarks  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
PER_PAGE = 8
COLUMNS = 2
SIZE = (512, 560)

# Views that show a morph best: profile for forward/backward motion, low for the tongue.
FACE = {"target": (0.0, -0.03, 0.02), "distance": 0.3}
SIDE_VIEW = {**FACE, "yaw": 55.0}
QUARTER = {**FACE, "yaw": 35.0}
MOUTH_VIEW = {"target": (0.0, -0.07, 0.02), "distance": 0.2}
VIEWS = {"AU29": SIDE_VIEW, "AU18": SIDE_VIEW, "AU18_a": SIDE_VIEW, "AU18+AU24": SIDE_VIEW,
         "AU21": {"target": (0.0, -0.1, 0.0), "distance": 0.5, "yaw": 35.0},
         "AU31": QUARTER, "AU33": QUARTER, "AU34": QUARTER, "AU35": QUARTER}

# The tongue shapes that stay inside a closed mouth are shown with the jaw dropped.
CONTEXT = {"tongue_back_up": {"AU26": 1.0}, "tongue_up": {"AU26": 1.0}, "tongue_wide": {"AU26": 1.0}}


def view_for(mid: str, region: str) -> dict:
    if mid in VIEWS:
        return VIEWS[mid]
    if region == "tongue" or mid in ("AU28", "AU28_a", "AU28_bottom", "AU32", "AU37"):
        return MOUTH_VIEW
    return FACE


def largest(face, weights: dict, n: int = 2, correctives: bool = True) -> str:
    """The n largest landmark displacements, for the label."""
    m = face.measure(weights, correctives=correctives)
    top = sorted(m.items(), key=lambda kv: -abs(kv[1]))[:n]
    return ", ".join(f"{k} {v:+.1f} mm" for k, v in top if abs(v) >= 0.05) or "no landmark moves"


class Sheets:
    def __init__(self, glb: Path, out: Path):
        self.model = render.load_model(glb)
        self.face = landmarks.Face.load(glb)
        self.out = out
        self.neutral: dict[str, object] = {}
        (out / "morphs").mkdir(parents=True, exist_ok=True)

    def shot(self, weights: dict, view: dict):
        return render.render_face(self.model, weights, SIZE, view)

    def neutral_for(self, view: dict, context: dict):
        key = repr((sorted(view.items()), sorted(context.items())))
        if key not in self.neutral:
            self.neutral[key] = self.shot(context, view)
        return self.neutral[key]

    def morph_tile(self, m: dict):
        mid = m["id"]
        view, context = view_for(mid, m["region"]), CONTEXT.get(mid, {})
        pair = render.contact_sheet([("neutral", self.neutral_for(view, context)),
                                     (f"{mid} = 1", self.shot({**context, mid: 1.0}, view))],
                                    columns=2, label_height=0)
        pair.save(self.out / "morphs" / f"{mid}.png")
        note = "  (AU26 = 1 on both sides)" if context else ""
        return f"{mid}: {m['name']}{note}\n{largest(self.face, {mid: 1.0})}", pair

    def corrective_tile(self, name: str, aus: list[str]):
        w = {a: 1.0 for a in aus}
        view = VIEWS.get(name, FACE)
        plain = self.shot(w, view)
        fixed = self.shot({**w, name: 1.0}, view)
        trio = render.contact_sheet([("neutral", self.neutral_for(view, {})), ("sum", plain),
                                     ("corrected", fixed)], columns=3, label_height=0)
        trio.save(self.out / "morphs" / f"{name}.png")
        return (f"{name}: neutral | plain sum of its AUs at 1 | with the corrective\n"
                f"sum: {largest(self.face, w, 3, correctives=False)}\n"
                f"corrected: {largest(self.face, w, 3)}"), trio


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--glb", type=Path, default=ROOT / "avatars" / "makehuman-bust.glb")
    ap.add_argument("--morphset", type=Path, default=ROOT / "morphsets" / "azee94.toml")
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "avatar-sheet")
    ap.add_argument("--only", default="", help="comma-separated morph or corrective names")
    args = ap.parse_args(argv)

    with open(args.morphset, "rb") as f:
        morphs = tomllib.load(f)["morph"]
    only = {x for x in args.only.split(",") if x}
    sheets = Sheets(args.glb, args.out)
    tiles = [sheets.morph_tile(m) for m in morphs if not only or m["id"] in only]
    for page in range(0, len(tiles), PER_PAGE):
        sheet = render.contact_sheet(tiles[page:page + PER_PAGE], columns=COLUMNS, label_height=40)
        path = args.out / f"sheet-{page // PER_PAGE + 1}.png"
        sheet.save(path)
        print(path)
    fixes = [sheets.corrective_tile(n, aus) for n, aus in sheets.face.correctives.items() if not only or n in only]
    if fixes:
        path = args.out / "correctives.png"
        render.contact_sheet(fixes, columns=1, label_height=56).save(path)
        print(path)


if __name__ == "__main__":
    main()
