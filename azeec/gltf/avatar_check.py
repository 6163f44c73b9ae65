"""`azeec avatar-check AVATAR`: which AZee morphs an avatar shows, and through which targets."""
from __future__ import annotations

import json
import sys

from azeec.base.diagnostics import CompileError
from azeec.base.diagnostics.render import as_json, render, shown
from azeec.data.plan import describe, plan
from azeec.data.profiles import APPROX, EXACT, MISSING
from azeec.gltf.avatar import load_avatar
from azeec.pipeline.joints import BONES, find_rig


def report(avatar, the_plan, rig=None) -> dict:
    counts = the_plan.counts()
    joints = {"rig": rig.name if rig else None,
              "bones": {b: [{"node": j.node, "name": j.name, "share": j.share} for j in (rig.bones.get(b, ()) if rig
                                                                                         else ())] for b in BONES}}
    return {
        "joints": joints,
        "avatar": avatar.source,
        "profiles": the_plan.profile_names(),
        "forced": the_plan.forced,
        "nodes": [{"node": n.node, "name": n.label, "mesh": n.mesh, "targets": len(n.names),
                   "profile": n.profile.name if n.profile else None, "matched": n.score, "scores": n.scores}
                  for n in the_plan.nodes],
        "morphs": [{"id": c.morph, "quality": c.quality, "profile": c.profile, "targets": c.targets,
                    "note": c.note} for c in the_plan.coverage.values()],
        "counts": {"exact": counts[EXACT], "approximate": counts[APPROX], "missing": counts[MISSING],
                   "total": len(the_plan.coverage)},
    }


def run(args) -> int:
    try:
        avatar = load_avatar(args.avatar)
        the_plan = plan(avatar, args.profile, args.profile_file)
        rig = find_rig(avatar.gltf, args.profile_file)
    except CompileError as exc:
        for d in exc.diagnostics:
            print(as_json(d) if args.diagnostics == "json" else render(d), file=sys.stderr)
        return 1
    data = report(avatar, the_plan, rig)
    if args.json:
        print(json.dumps(data, indent=2))
        return 0
    out = [f"avatar {avatar.source}"]
    if not the_plan.nodes:
        out.append("  no mesh with morph targets")
    for n in data["nodes"]:
        chosen = (f"profile {n['profile']} ({n['matched']} of {n['targets']} targets matched)"
                  if n["profile"] else "not driven (no profile matches its targets)")
        out.append(f"  node {n['node']} {n['name']!r}: {n['targets']} targets, {chosen}")
    out.append("")
    where = f"rig {data['joints']['rig']}" if data["joints"]["rig"] else "no rig found"
    for bone, joints in data["joints"]["bones"].items():      # head, neck and eye turns
        names = ", ".join(j["name"] for j in joints) or "-"
        out.append(f"{bone}: {names} ({where})")
    out.append("")
    out.append(f"{'morph':18} {'shown':8} {'profile':8} targets")
    for m in data["morphs"]:
        label = {EXACT: "exact", APPROX: "approx", MISSING: "-"}[m["quality"]]
        targets = describe(m["targets"]) if m["targets"] else ""
        note = f"  ({m['note']})" if m["note"] else ""
        out.append(f"{m['id']:18} {label:8} {m['profile'] or '':8} {targets}{note}".rstrip())
    c = data["counts"]
    out.append("")
    out.append(f"{c['exact']} exact, {c['approximate']} approximate, {c['missing']} missing "
               f"(of {c['total']} AZee morphs)")

    print("\n".join(shown(line) for line in out))   # names come from the avatar's JSON
    return 0
