"""load_mjcf on every MJCF of dm_control against MuJoCo.

The files are dm_control's own (``suite/*.xml`` and
``locomotion/walkers/assets/**/*.xml``), found from the installed package's
location without importing it (``pip install dm-control`` ships them; the
files need nothing else).  Each file MuJoCo compiles is loaded by ninpos and
compared with ``mujoco.mj_kinematics`` at ``qpos0`` and at two random
configurations: every body and site within 1e-9.  Files MuJoCo does not
compile are listed with the reason, and the test checks both that MuJoCo
still refuses them and that ninpos loads them (what MuJoCo misses is not
kinematics); files ninpos refuses would be listed the same way, as expected
refusals with a reason.
"""

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from mjcf_check import assert_matches_mujoco, random_qpos

from ninpos import load_mjcf

mujoco = pytest.importorskip("mujoco", reason="MuJoCo is the reference "
                             "(pip install 'ninpos[test-peers]')")
_spec = importlib.util.find_spec("dm_control")
if _spec is None or not _spec.submodule_search_locations:
    pytest.skip("dm_control's MJCF files are not installed (pip install dm-control; "
                "--no-deps is enough: only the files are read)", allow_module_level=True)
ROOT = Path(list(_spec.submodule_search_locations)[0])
FILES = sorted(str(p.relative_to(ROOT)) for p in
               [*ROOT.glob("suite/*.xml"), *ROOT.glob("locomotion/walkers/assets/**/*.xml")])

#: Files MuJoCo does not compile as they are, and why.
MUJOCO_REFUSES = {
    "locomotion/walkers/assets/build_fruitfly/assets/drosophila.xml":
        "its meshes (*.msh) are not shipped: dm_control builds them",
    "locomotion/walkers/assets/build_fruitfly/fruitfly.xml":
        "its meshes (*.msh) are not shipped: dm_control builds them",
    "locomotion/walkers/assets/build_fruitfly/floor.xml":
        "it includes fruitfly.xml, whose meshes are not shipped",
    "locomotion/walkers/assets/dog_v2/scene.xml":
        "its texture 'grid' is defined twice (MuJoCo: repeated name)",
}
#: Files ninpos refuses, and why (none: every file loads).
NINPOS_REFUSES: dict[str, str] = {}


@pytest.fixture(autouse=True)
def _mujoco_log_in_tmp(tmp_path, monkeypatch):
    """MuJoCo writes its warnings to MUJOCO_LOG.TXT in the current directory."""
    monkeypatch.chdir(tmp_path)


def _outcome(f):
    if f in NINPOS_REFUSES:
        return "ninpos refuses: " + NINPOS_REFUSES[f]
    if f in MUJOCO_REFUSES:
        return "mujoco refuses: " + MUJOCO_REFUSES[f]
    return "compared"


def test_the_files_are_found():
    assert len(FILES) >= 30
    assert "suite/humanoid.xml" in FILES
    for listed in [*MUJOCO_REFUSES, *NINPOS_REFUSES]:
        assert listed in FILES, f"{listed} is listed but not installed"


@pytest.mark.parametrize("path", FILES)
def test_against_mujoco(path):
    full = ROOT / path
    outcome = _outcome(path)
    if outcome.startswith("ninpos refuses"):
        with pytest.raises(ValueError):
            load_mjcf(full)
        return
    if outcome.startswith("mujoco refuses"):
        with pytest.raises(ValueError):
            mujoco.MjModel.from_xml_path(str(full))
        model = load_mjcf(full)
        assert len(model.body_names) >= 1
        return
    m = mujoco.MjModel.from_xml_path(str(full))
    model = load_mjcf(full)
    assert model.nq == m.nq
    np.testing.assert_allclose(model.qpos0, m.qpos0, rtol=0, atol=1e-12)
    rng = np.random.default_rng(sum(map(ord, path)))
    configs = [m.qpos0, random_qpos(m, rng), random_qpos(m, rng)]
    for qpos in configs:
        assert_matches_mujoco(model, m, qpos)
    # the batch of the same configurations, in one call
    batch = model.poses(qpos=np.array(configs))
    for qpos, poses in zip(configs, batch, strict=True):
        assert_matches_mujoco(model, m, qpos, poses=poses)
