"""The rig in Blender: a live armature built from the USD rig, and shots exported back to USD."""
