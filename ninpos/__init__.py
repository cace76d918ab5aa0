"""ninpos: coordinate-frame trees for Python (a port of ninbot.pos)."""
