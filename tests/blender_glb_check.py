"""Run inside Blender: import a .glb, play it, and dump what Blender shows.

    blender -b --factory-startup --python tests/blender_glb_check.py -- IN.glb OUT.npz [FPS]

FPS (optional) is set as the scene's frame rate before the import. The dump holds, for every
integer frame of the imported animation, the world coordinates (Blender's axes) of every vertex
of the mesh objects, and the shape keys' names and slider ranges, the scene's frame rate, the
animation's key range and the scene's custom properties (the file's scene extras).
"""

import json
import sys

import bpy
import numpy as np

argv = sys.argv[sys.argv.index("--") + 1 :]
src, out = argv[0], argv[1]


def fresh_scene():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    if len(argv) > 2:
        scene.render.fps = int(argv[2])
        scene.render.fps_base = 1.0
    return scene


scene = fresh_scene()
shading = "NORMALS"
try:
    bpy.ops.import_scene.gltf(filepath=src)
except RuntimeError as exc:  # an operator's Python error arrives as a RuntimeError
    # Debian 12's Blender 3.4.1 with its numpy 1.24: "Shading: Use Normal Data" (the default) calls
    # the removed np.bool; "Shading: Smooth" does not (docs/exports.md).
    if "bool" not in str(exc):
        raise
    scene = fresh_scene()
    shading = "SMOOTH"
    bpy.ops.import_scene.gltf(filepath=src, import_shading="SMOOTH")
meshes = [o for o in scene.objects if o.type == "MESH"]
assert len(meshes) == 1, [o.name for o in scene.objects]
obj = meshes[0]
keys = obj.data.shape_keys
blocks = [kb for kb in keys.key_blocks][1:]  # the first is the basis
ranges = []
for owner in (keys, obj, obj.parent):
    ad = getattr(owner, "animation_data", None) if owner is not None else None
    if ad is not None and ad.action is not None:
        ranges.append(list(ad.action.frame_range))
first = min(r[0] for r in ranges)
last = max(r[1] for r in ranges)
frames = list(range(int(round(first)), int(np.floor(last + 1e-6)) + 1))
coords = []
for f in frames:
    scene.frame_set(f)
    dg = bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(dg)
    mesh = ev.to_mesh()
    co = np.empty(len(mesh.vertices) * 3, np.float64)
    mesh.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3)
    m = np.array(ev.matrix_world)
    coords.append(co @ m[:3, :3].T + m[:3, 3])
    ev.to_mesh_clear()
info = {
    "import_shading": shading,
    "fps": scene.render.fps / scene.render.fps_base,
    "scene_frame_start": scene.frame_start,
    "scene_frame_end": scene.frame_end,
    "action_ranges": ranges,
    "frames": frames,
    "shape_keys": [kb.name for kb in blocks],
    "slider_min": [kb.slider_min for kb in blocks],
    "slider_max": [kb.slider_max for kb in blocks],
    "scene_properties": {k: (v if isinstance(v, (int, float, str)) else str(v)) for k, v in scene.items()},
    "n_vertices": len(obj.data.vertices),
    "materials": [m.name for m in obj.data.materials],
    "uv_layers": [u.name for u in obj.data.uv_layers],
    "images": [i.name for i in bpy.data.images],
}
np.savez(out, coords=np.array(coords), info=json.dumps(info))
print("blender-check-done", out)
