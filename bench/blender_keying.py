"""Runs inside the bpy venv (Python 3.11, bpy 5.0, numpy<2), started by bench/blender_route.py.

The route users take today: import the avatar .glb into Blender, key its shape keys with the
weights azeec's scheduler produced (same key times, same values), export a .glb. Reads a JSON
job file, prints one JSON line of timings. Not a test module; never imported by azeec.

    venv-bpy/bin/python bench/blender_keying.py job.json

job: {"avatar": path, "output": path, "fps": 30, "method": "insert" | "foreach",
      "times": [s, ...], "weights": {shape key name: [value per time]}, "interpolation": "LINEAR",
      "morph_normals": true | false}
morph_normals: the exporter's export_morph_normal (its default is on).
method insert: `key_block.value = v; key_block.keyframe_insert("value", frame=f)` per key, the
way scripts and tutorials key shape keys; foreach: fcurves filled with keyframe_points.foreach_set
(Blender 5.0 slotted actions: layer -> strip -> channelbag), the fastest Python route.
"""
import time

T0 = time.perf_counter()
import json  # noqa: E402
import struct  # noqa: E402
import sys  # noqa: E402

job = json.load(open(sys.argv[1]))
times = {}
mark = time.perf_counter()


def lap(name):
    global mark
    now = time.perf_counter()
    times[name] = now - mark
    mark = now


import bpy  # noqa: E402
lap("import bpy")
bpy.ops.wm.read_factory_settings(use_empty=True)
if not hasattr(bpy.ops.import_scene, "gltf"):
    import addon_utils
    addon_utils.enable("io_scene_gltf2", default_set=True)
lap("empty scene")
bpy.ops.import_scene.gltf(filepath=job["avatar"])
lap("import avatar glb")

fps = job["fps"]
scene = bpy.context.scene
scene.render.fps = int(round(fps))
scene.render.fps_base = scene.render.fps / fps
frames = [t * fps for t in job["times"]]
scene.frame_start, scene.frame_end = 0, int(max(frames) + 0.999)
weights = job["weights"]
interp = job.get("interpolation", "LINEAR")
keyed = 0
for obj in [o for o in scene.objects if o.type == "MESH" and o.data.shape_keys]:
    key = obj.data.shape_keys
    blocks = {kb.name: kb for kb in key.key_blocks}
    names = [n for n in weights if n in blocks]
    if not names:
        continue
    if job["method"] == "insert":
        for name in names:
            kb = blocks[name]
            for f, v in zip(frames, weights[name]):
                kb.value = v
                kb.keyframe_insert("value", frame=f)
                keyed += 1
        action = key.animation_data.action
        for layer in action.layers:
            for strip in layer.strips:
                for bag in strip.channelbags:
                    for fc in bag.fcurves:
                        for kp in fc.keyframe_points:
                            kp.interpolation = interp
    else:
        anim = key.animation_data or key.animation_data_create()
        action = bpy.data.actions.new(f"{obj.name}-utterance")
        slot = action.slots.new(id_type="KEY", name=key.name)
        anim.action = action
        anim.action_slot = slot
        strip = action.layers.new("azeec").strips.new(type="KEYFRAME")
        bag = strip.channelbag(slot, ensure=True)
        code = {"CONSTANT": 0, "LINEAR": 1, "BEZIER": 2}[interp]
        for name in names:
            fc = bag.fcurves.new(f'key_blocks["{name}"].value')
            values = weights[name]
            fc.keyframe_points.add(len(values))
            co = [x for pair in zip(frames, values) for x in pair]
            fc.keyframe_points.foreach_set("co", co)
            fc.keyframe_points.foreach_set("interpolation", [code] * len(values))
            fc.update()
            keyed += len(values)
lap("keying")
# morph normals on is the exporter's default (a normal delta per vertex per shape key: about 5x
# the file); off writes position deltas only, as azeec's own file is closer to.
bpy.ops.export_scene.gltf(filepath=job["output"], export_format="GLB",
                          export_morph_normal=job.get("morph_normals", True))
lap("export glb")

with open(job["output"], "rb") as handle:
    data = handle.read()
length = struct.unpack_from("<I", data, 12)[0]
doc = json.loads(data[20:20 + length])
anims = doc.get("animations", [])
print(json.dumps(dict(times=times, total_in_process=time.perf_counter() - T0, keys_set=keyed, bytes=len(data),
                      animations=len(anims), channels=sum(len(a["channels"]) for a in anims),
                      blender=bpy.app.version_string)))
