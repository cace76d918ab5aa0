"""A small typed program using ninpos, checked with ``mypy --strict`` against
the shipped stubs (``tools/check_typing.py``); also runs as a script."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

import ninpos
from ninpos import WCS, Coordsys, CoordTf, CoordValue, HopLimitExceededError, mapCS
from ninpos.traits import Rigid2, Traits


def translation(x: float, y: float, z: float) -> npt.NDArray[np.float64]:
    m = np.eye(4)
    m[:3, 3] = [x, y, z]
    return m


def arm(depth: int) -> list[Coordsys]:
    links: list[Coordsys] = []
    parent: Coordsys | ninpos.WCS_t = WCS
    for i in range(depth):
        cs = Coordsys(parent, translation(1.0, 0.0, 0.0), name=f"link{i}")
        links.append(cs)
        parent = cs
    return links


def main() -> None:
    links = arm(4)
    tool: Coordsys = links[-1]
    world: npt.NDArray[np.float64] = tool.tf_to_WCS()
    assert world[0, 3] == 4.0
    t: CoordTf = mapCS(tool, links[0])
    back: CoordTf = t.inverse() @ mapCS(links[0], links[0])
    assert back.src == links[0]
    p: CoordValue = tool.point([0.0, 1.0, 0.0])
    q_world: npt.NDArray[np.float64] = p.q_in(WCS)
    assert q_world.tolist() == [4.0, 1.0, 0.0]
    moved: npt.NDArray[np.float64] = t([0.0, 0.0, 0.0])
    assert moved.tolist() == [3.0, 0.0, 0.0]
    with tool:
        assert tool.locked
    depth: int = tool.depth
    traits: Traits = tool.traits
    planar = Coordsys(WCS, np.eye(3), traits=Rigid2)
    assert traits.name == "Rigid3" and planar.traits is Rigid2 and depth == 4
    try:
        tool.tf_to_WCS(hop_limit=2)
    except HopLimitExceededError as err:
        assert "hop_limit=2" in str(err)
    limit: int = ninpos.pos_offset_default_hop_limit
    include: str = ninpos.get_include()
    print(f"ok: depth {depth}, default hop limit {limit}, include {include}")


if __name__ == "__main__":
    main()
