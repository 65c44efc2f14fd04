"""The preview stage: a smooth unit sphere at the origin and an orthographic camera looking +Y."""
import math

import bmesh
import bpy


def build(scene, size):
    """Replaces the scene's objects with the stage; returns the (selected) sphere.

    The camera frames the sphere with a 10 % margin, so it covers pi/4 / 1.1^2 of the image.
    """
    for obj in list(scene.objects):
        bpy.data.objects.remove(obj)
    mesh = bpy.data.meshes.new("Preview sphere")
    bm = bmesh.new()
    bmesh.ops.create_uvsphere(bm, u_segments=96, v_segments=48, radius=1.0)
    bm.to_mesh(mesh)
    bm.free()
    mesh.shade_smooth()
    ball = bpy.data.objects.new("Preview sphere", mesh)
    cam = bpy.data.objects.new("Preview camera", bpy.data.cameras.new("Preview camera"))
    cam.data.type, cam.data.ortho_scale = "ORTHO", 2.2
    cam.location, cam.rotation_euler = (0.0, -5.0, 0.0), (math.pi / 2, 0.0, 0.0)
    for obj in (ball, cam):
        scene.collection.objects.link(obj)
    scene.camera = cam
    ball.select_set(True)
    r = scene.render
    r.resolution_x = r.resolution_y = size
    r.resolution_percentage = 100
    return ball
