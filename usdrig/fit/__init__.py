"""Fitting: a template's widgets placed from a character's meshes (`usdrig fit`)."""
