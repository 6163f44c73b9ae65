"""Build tests/avatars/blender-facs-arkit.glb with Blender's own glTF exporter.

Run once, in a venv with bpy (Blender 5.0.1 as a module, Python 3.11 only):

    python3 -m venv /tmp/venv-bpy && /tmp/venv-bpy/bin/pip install bpy
    /tmp/venv-bpy/bin/python tests/avatars/make_blender_avatar.py

The file is committed, so the tests do not need bpy.  It holds what a user's avatar
exported from Blender holds, none of it made by azeec:

  * an armature `Rig` (bones root > head > jaw) with an action `Idle` (head nod),
    exported as a skin and an animation;
  * `Head`, a low-poly sphere skinned to the rig, with a material `Skin` that has an
    8x8 PNG texture (an image in a bufferView), and shape keys named FACS-style:
    morph-AU1, morph-AU2_L, morph-AU2_R, morph-AU4, morph-AU12_L, morph-AU12_R,
    morph-AU26, morph-AU43;
  * `Teeth`, a small box with ARKit-named shape keys: jawOpen, mouthSmileLeft,
    mouthSmileRight, tongueOut, and a plain material `Enamel`.
"""
from __future__ import annotations

import sys
from pathlib import Path

import bpy

OUT = Path(__file__).resolve().parent / "blender-facs-arkit.glb"
FACS_KEYS = {  # name -> (vertex selector, displacement)
    "morph-AU1": (lambda v: v.z > 0.5 and abs(v.x) < 0.3, (0, 0, 0.05)),
    "morph-AU2_L": (lambda v: v.z > 0.5 and v.x > 0.3, (0, 0, 0.05)),
    "morph-AU2_R": (lambda v: v.z > 0.5 and v.x < -0.3, (0, 0, 0.05)),
    "morph-AU4": (lambda v: v.z > 0.4, (0, 0, -0.04)),
    "morph-AU12_L": (lambda v: -0.5 < v.z < 0 and v.x > 0.2, (0.03, 0, 0.04)),
    "morph-AU12_R": (lambda v: -0.5 < v.z < 0 and v.x < -0.2, (-0.03, 0, 0.04)),
    "morph-AU26": (lambda v: v.z < -0.5, (0, 0, -0.1)),
    "morph-AU43": (lambda v: 0.1 < v.z < 0.5 and v.y < 0, (0, 0, -0.03)),
}
ARKIT_KEYS = {
    "jawOpen": (lambda v: v.z < 0, (0, 0, -0.05)),
    "mouthSmileLeft": (lambda v: v.x > 0, (0.02, 0, 0.01)),
    "mouthSmileRight": (lambda v: v.x < 0, (-0.02, 0, 0.01)),
    "tongueOut": (lambda v: v.y < 0, (0, -0.05, 0)),
}


def shape_keys(obj, keys):
    obj.shape_key_add(name="Basis", from_mix=False)
    for name, (select, delta) in keys.items():
        key = obj.shape_key_add(name=name, from_mix=False)
        for vert, point in zip(obj.data.vertices, key.data):
            if select(vert.co):
                point.co = vert.co.x + delta[0], vert.co.y + delta[1], vert.co.z + delta[2]


def main() -> None:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps = 24

    arm_data = bpy.data.armatures.new("Rig")
    rig = bpy.data.objects.new("Rig", arm_data)
    scene.collection.objects.link(rig)
    bpy.context.view_layer.objects.active = rig
    bpy.ops.object.mode_set(mode="EDIT")
    root = arm_data.edit_bones.new("root")
    root.head, root.tail = (0, 0, -1.5), (0, 0, -1.0)
    head = arm_data.edit_bones.new("head")
    head.head, head.tail, head.parent = (0, 0, -1.0), (0, 0, 0.0), root
    jaw = arm_data.edit_bones.new("jaw")
    jaw.head, jaw.tail, jaw.parent = (0, 0, -0.2), (0, -0.6, -0.5), head
    bpy.ops.object.mode_set(mode="OBJECT")

    bpy.ops.mesh.primitive_uv_sphere_add(segments=12, ring_count=8, radius=1.0)
    face = bpy.context.active_object
    face.name = face.data.name = "Head"
    image = bpy.data.images.new("skin", 8, 8)
    image.pixels = [c for i in range(64) for c in ((0.9, 0.7, 0.6, 1.0) if (i + i // 8) % 2 else (0.8, 0.6, 0.5, 1.0))]
    image.pack()
    skin = bpy.data.materials.new("Skin")
    skin.use_nodes = True
    bsdf = skin.node_tree.nodes["Principled BSDF"]
    tex = skin.node_tree.nodes.new("ShaderNodeTexImage")
    tex.image = image
    skin.node_tree.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    face.data.materials.append(skin)
    shape_keys(face, FACS_KEYS)

    bpy.ops.mesh.primitive_cube_add(size=0.4, location=(0, -0.7, -0.4))
    teeth = bpy.context.active_object
    teeth.name = teeth.data.name = "Teeth"
    enamel = bpy.data.materials.new("Enamel")
    enamel.diffuse_color = (0.95, 0.95, 0.9, 1.0)
    teeth.data.materials.append(enamel)
    shape_keys(teeth, ARKIT_KEYS)

    for obj, bone in ((face, "head"), (teeth, "jaw")):
        group = obj.vertex_groups.new(name=bone)
        group.add([v.index for v in obj.data.vertices], 1.0, "REPLACE")
        obj.parent = rig
        mod = obj.modifiers.new("Armature", "ARMATURE")
        mod.object = rig

    bpy.context.view_layer.objects.active = rig
    bpy.ops.object.mode_set(mode="POSE")
    pose = rig.pose.bones["head"]
    pose.rotation_mode = "XYZ"
    rig.animation_data_create()
    rig.animation_data.action = bpy.data.actions.new("Idle")
    for frame, angle in ((0, 0.0), (12, 0.15), (24, 0.0)):
        pose.rotation_euler = (angle, 0.0, 0.0)
        pose.keyframe_insert("rotation_euler", frame=frame)
    bpy.ops.object.mode_set(mode="OBJECT")

    bpy.ops.export_scene.gltf(filepath=str(OUT), export_format="GLB", export_animations=True,
                              export_morph=True, export_skins=True, export_apply=False)
    print(f"wrote {OUT} ({OUT.stat().st_size} bytes)", file=sys.stderr)


if __name__ == "__main__":
    main()
