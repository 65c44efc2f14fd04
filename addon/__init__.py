"""The engine, in the order the data flows: `core` (no Blender) turns an image into a stored
model; `blender` reads the world from Blender and brings the model into it. `blender` imports
`core`, never the reverse."""
