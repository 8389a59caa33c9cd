"""Procedural, CoACD-decomposed meshes for the tasks (lightbulb, sockets, plug, pegs, boards)."""
