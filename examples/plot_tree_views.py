"""
Seeing a tree: text, Graphviz and matplotlib
============================================

Named frames (tf2-style) printed as a tree, with a locked frame and an
unconnected one; the same tree as Graphviz DOT source (what ``view_frames``
draws; render it with ``dot -Tpdf`` or ``python -m ninpos.show robot.urdf
--dot tree.pdf``); and plotted.
"""

import numpy as np

from ninpos import Frames, plot_frames, to_dot, transforms

fr = Frames()
fr.add("base", "world", transforms.translation([1.0, 0.0, 0.0]))
fr.add("arm", "base", transforms.from_euler("z", 90, [0.0, 0.0, 0.5], degrees=True))
fr.add("tool", "arm", transforms.translation([0.4, 0.0, 0.0]))
fr.set("camera", "base", transforms.from_euler("y", 30, [0.2, 0.0, 1.0], degrees=True))
fr.set("lidar", "mount", np.eye(4))          # "mount" was never set: unconnected
fr["camera"].lock()
print(fr)                                    # str(fr) is show_tree(fr)

# %%
print(to_dot(fr))

# %%
ax = plot_frames(fr, length=0.2, labels="all")   # by default, only roots and leaves
ax.view_init(elev=25, azim=-70)
