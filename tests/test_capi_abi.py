"""The C API is an ABI: entries may be added, never removed or changed.

``tests/capi_abi.json`` freezes three things:

* ``capsules``: the C signature of every function in
  ``ninpos.capi.__pyx_capi__`` (Cython names each capsule by that signature,
  and checks it when a consumer imports the function);
* ``declarations``: each ``cdef`` function declaration of the shipped
  ``capi.pxd`` with its exception spec (which the capsule name does not carry,
  yet consumers compile against);
* ``constants``: the status codes and kinds (C enum values);
* ``versions``: the ``POS_CAPI_VERSION`` in which each function came.

Entries are added with a new version: a function that the golden file does
not hold yet fails the guard unless ``POS_CAPI_VERSION`` is higher than the
golden file's, and the version itself may only grow.  After adding an entry
on purpose (and bumping the version in capi.pxd), refresh the file with
``python tests/test_capi_abi.py --update`` and review the diff: it must only
add lines (and raise the version).
"""

import ctypes
import json
import re
import sys
from pathlib import Path

import ninpos
import ninpos.capi

GOLDEN = Path(__file__).with_name("capi_abi.json")

_get_name = ctypes.pythonapi.PyCapsule_GetName
_get_name.restype = ctypes.c_char_p
_get_name.argtypes = [ctypes.py_object]


def capsules():
    return {k: _get_name(v).decode() for k, v in sorted(ninpos.capi.__pyx_capi__.items())}


def _pxd_text():
    # The .pxd a consumer compiles against: found through get_include().
    return (Path(ninpos.get_include()) / "ninpos" / "capi.pxd").read_text()


def declarations():
    """``{function name: normalised declaration}`` of the shipped capi.pxd."""
    code = "\n".join(line.split("#", 1)[0] for line in _pxd_text().splitlines())
    out = {}
    for m in re.finditer(r"^cdef\s+[^\n]*?\bpos_\w+\s*\([^)]*\)[^\n]*", code, re.M):
        decl = " ".join(m.group(0).split())
        name = re.search(r"\b(pos_\w+)\s*\(", decl).group(1)
        out[name] = decl
    return dict(sorted(out.items()))


def constants():
    found = re.findall(r'^\s+(POS_\w+)\s+"\w+"\s*=\s*(-?\d+)', _pxd_text(), re.M)
    return {k: int(v) for k, v in sorted(found)}


def current():
    return {"capsules": capsules(), "declarations": declarations(), "constants": constants()}


VERSION = "POS_CAPI_VERSION"


def _diff(golden, now):
    """What ``now`` removed or changed of ``golden``, and entries added
    without a higher version."""
    problems = []
    for section, entries in golden.items():
        if section == "versions":
            continue
        have = now.get(section, {})
        for name, value in entries.items():
            if name not in have:
                problems.append(f"{section}: {name} was removed")
            elif name == VERSION and section == "constants":
                if have[name] < value:
                    problems.append(f"constants: {VERSION} went down from {value} to "
                                    f"{have[name]}")
            elif have[name] != value:
                problems.append(f"{section}: {name} changed from {value!r} to {have[name]!r}")
    added = sorted(set(now["capsules"]) - set(golden["capsules"]))
    old, new = golden["constants"][VERSION], now["constants"].get(VERSION, 0)
    if added and new <= old:
        problems.append(f"capsules: {', '.join(added)} added without a new {VERSION} "
                        f"(still {new}): bump it in capi.pxd")
    return problems


def _versions(golden, now):
    """``versions`` for ``now``: the golden file's, and the present version
    for the functions it does not hold."""
    since = dict(golden.get("versions", {}))
    for name in now["capsules"]:
        since.setdefault(name, now["constants"][VERSION])
    return dict(sorted(since.items()))


def test_abi_has_no_removed_or_changed_entry():
    golden = json.loads(GOLDEN.read_text())
    assert not _diff(golden, current())


def test_golden_versions_cover_every_function_up_to_the_version():
    golden = json.loads(GOLDEN.read_text())
    assert set(golden["versions"]) == set(golden["capsules"])
    assert max(golden["versions"].values()) == golden["constants"][VERSION]
    assert golden["versions"] == _versions(golden, golden)


def test_every_capsule_is_declared_in_the_pxd():
    assert set(capsules()) == set(declarations())


def test_every_nogil_declaration_has_an_explicit_exception_spec():
    for name, decl in declarations().items():
        assert re.search(r"\b(noexcept|except\??\s*(-1|NULL))\b", decl), name
        if "nogil" not in decl:          # the handle accessors need the GIL
            assert name in ("pos_coordsys_node", "pos_coordsys_kind", "pos_frames_handle"), name


def test_guard_fails_on_removed_or_changed_and_passes_on_added():
    golden = json.loads(GOLDEN.read_text())
    now = current()
    added = json.loads(json.dumps(now))
    added["capsules"]["pos_new_thing"] = "int (void)"
    added["constants"][VERSION] += 1
    assert not _diff(golden, added)
    removed = json.loads(json.dumps(now))
    del removed["capsules"]["pos_walk"]
    assert _diff(golden, removed) == ["capsules: pos_walk was removed"]
    changed = json.loads(json.dumps(now))
    changed["declarations"]["pos_walk"] = changed["declarations"]["pos_walk"].replace(
        "noexcept", "except -1")
    assert len(_diff(golden, changed)) == 1
    changed = json.loads(json.dumps(now))
    changed["constants"]["POS_OK"] = 1
    assert _diff(golden, changed) == ["constants: POS_OK changed from 0 to 1"]
    lower = json.loads(json.dumps(now))
    lower["constants"][VERSION] = golden["constants"][VERSION] - 1
    assert len(_diff(golden, lower)) == 1


def test_guard_demands_a_new_version_for_added_entries():
    golden = json.loads(GOLDEN.read_text())
    now = current()
    added = json.loads(json.dumps(now))
    added["capsules"]["pos_new_thing"] = "int (void)"
    assert _diff(golden, added) == [
        f"capsules: pos_new_thing added without a new {VERSION} "
        f"(still {golden['constants'][VERSION]}): bump it in capi.pxd"]
    added["constants"][VERSION] = golden["constants"][VERSION] + 1
    assert not _diff(golden, added)
    assert _versions(golden, added)["pos_new_thing"] == golden["constants"][VERSION] + 1
    assert _versions(golden, added)["pos_walk"] == golden["versions"]["pos_walk"]


if __name__ == "__main__":
    if sys.argv[1:] != ["--update"]:
        raise SystemExit("usage: python tests/test_capi_abi.py --update")
    old, now = json.loads(GOLDEN.read_text()), current()
    problems = _diff(old, now)
    if problems:
        raise SystemExit("refusing to update:\n" + "\n".join(problems))
    now["versions"] = _versions(old, now)
    GOLDEN.write_text(json.dumps(now, indent=2) + "\n")
    print(f"wrote {GOLDEN}")
