"""Draw docs/_static/robot.png, the UR5 of the README and the site's front page.

    python tools/robot_png.py     (needs matplotlib and example-robot-data)
"""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ninpos import load_urdf, plot_frames  # noqa: E402
from ninpos.urdf import example_robots  # noqa: E402

OUT = Path(__file__).resolve().parent.parent / "docs" / "_static" / "robot.png"


def main() -> None:
    robots = example_robots()
    if robots is None:
        raise SystemExit("needs example-robot-data: pip install example-robot-data")
    ur5 = load_urdf(robots / "ur_description" / "urdf" / "ur5_robot.urdf")
    ur5.set_q([0.0, -1.2, 1.5, -1.9, -1.57, 0.0])
    fig = plt.figure(figsize=(4, 4))
    ax = fig.add_subplot(projection="3d")
    plot_frames(ur5, ax, length=0.07)
    ax.set_title("UR5 (example-robot-data), ninpos.plot_frames", fontsize=8)
    ax.view_init(elev=20, azim=-60)
    fig.savefig(OUT, dpi=100)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
