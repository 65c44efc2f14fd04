"""The thin bpy layer: it imports the core, never the reverse.

    world       the world's lighting read from its node tree: a colour, an image, or a render
    evaluate    any other world rendered by Cycles into a lat-long (evaluate_worker: in its own process)
    inputs      digests of what a projection read, per aspect, to tell what changed since
    projecting  one projection from world to stored model (read, background job, store)
    auto_update the stored model following its world (keyframes: a world's keyframes posed for a render)
    properties  the stored group read and written whole on the World
    settings    the core's projection settings as bpy properties
    nodes/      the node groups and preview materials that rebuild the lighting in EEVEE
    pictures    the model's maps as Blender images
    live        handlers that keep derived data in step with the stored coefficients
    stage, batch  the preview stage and headless conversion
    versions    what differs between the Blender lines
"""
