# Blender (Cycles) script of tests/cli_blender_cycles.sh, the setup docs/RENDERERS.md describes:
#   blender -b --factory-startup --python-exit-code 1 -P cycles_plane.py -- \
#           FILE.ies D W N OUT.exr cls|raw STRENGTH_W
# A point light with an IES Texture node at the origin, aimed down (-Z), lights a white
# Lambertian plane at z = -D; an orthographic camera looks down at the square |X|, |Y| <= W/2
# in N x N pixels. "cls": the IES lookup vector goes through the Mapping node of
# docs/RENDERERS.md (Vector type, scale (1, -1, 1), rotation Z -90 deg), which turns Cycles's
# clockwise C angle (C = atan2(x, y) + pi, C0 at -Y) into LM-63's (C0 at +X, C90 at +Y);
# "raw": the node's default vector. Writes OUT.exr (linear, Standard view transform) and
# OUT.exr.txt: N rows of N pixel values (red channel), the first row at Y = -W/2 + W/2N.
import math
import sys

import bpy

argv = sys.argv[sys.argv.index("--") + 1:]
ies, D, W, N, out, mode, strength = argv[0], float(argv[1]), float(argv[2]), int(argv[3]), argv[4], argv[5], float(argv[6])
bpy.ops.wm.read_factory_settings(use_empty=True)
sc = bpy.context.scene
sc.render.engine = 'CYCLES'
sc.cycles.device = 'CPU'
sc.cycles.samples = 16
sc.cycles.max_bounces = 0          # direct light only: the plane cannot light itself anyway
sc.cycles.use_denoising = False
sc.render.resolution_x = sc.render.resolution_y = N
sc.render.resolution_percentage = 100
sc.render.filter_size = 0.01       # each pixel sampled at its centre, as cls render --point
sc.view_settings.view_transform = 'Standard'
sc.view_settings.look = 'None'
sc.view_settings.exposure = 0.0
sc.view_settings.gamma = 1.0
sc.render.image_settings.file_format = 'OPEN_EXR'
sc.render.image_settings.color_depth = '32'
world = bpy.data.worlds.new("black")
world.use_nodes = True
world.node_tree.nodes["Background"].inputs[1].default_value = 0.0
sc.world = world

bpy.ops.mesh.primitive_plane_add(size=1.5 * W, location=(0.0, 0.0, -D))
mat = bpy.data.materials.new("white")
mat.use_nodes = True
nt = mat.node_tree
nt.nodes.remove(nt.nodes["Principled BSDF"])
diffuse = nt.nodes.new("ShaderNodeBsdfDiffuse")
diffuse.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
diffuse.inputs["Roughness"].default_value = 0.0   # Lambert
nt.links.new(diffuse.outputs[0], nt.nodes["Material Output"].inputs["Surface"])
bpy.context.object.data.materials.append(mat)

light = bpy.data.lights.new("lamp", 'POINT')
light.energy = strength            # W; 1 W gives cd / 177.83 W/sr (Cycles's D65 efficacy)
light.shadow_soft_size = 0.0
light.use_nodes = True
lt = light.node_tree
node = lt.nodes.new("ShaderNodeTexIES")
node.mode = 'EXTERNAL'
node.filepath = ies
if mode == "cls":
    coords = lt.nodes.new("ShaderNodeTexCoord")
    mapping = lt.nodes.new("ShaderNodeMapping")
    mapping.vector_type = 'VECTOR'
    mapping.inputs["Scale"].default_value = (1.0, -1.0, 1.0)
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, -math.pi / 2)
    lt.links.new(coords.outputs["Normal"], mapping.inputs["Vector"])
    lt.links.new(mapping.outputs["Vector"], node.inputs["Vector"])
elif mode != "raw":
    raise SystemExit("mode must be cls or raw, not " + mode)
lt.links.new(node.outputs["Fac"], lt.nodes["Emission"].inputs["Strength"])
lamp = bpy.data.objects.new("lamp", light)
sc.collection.objects.link(lamp)

cam = bpy.data.cameras.new("top")
cam.type = 'ORTHO'
cam.ortho_scale = W
camera = bpy.data.objects.new("top", cam)
camera.location = (0.0, 0.0, 1.0)  # looking down -Z, image right = +X, image up = +Y
sc.collection.objects.link(camera)
sc.camera = camera
sc.render.filepath = out
bpy.ops.render.render(write_still=True)
img = bpy.data.images.load(out)
px = img.pixels[:]                 # RGBA, bottom row first
with open(out + ".txt", "w") as f:
    for j in range(N):
        f.write(" ".join("%.8g" % px[4 * (j * N + i)] for i in range(N)) + "\n")
