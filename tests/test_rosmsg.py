"""The TFMessage decoder and ``read_tf_bag`` in bulk (docs/design.md, "Named
frames and robot models").

Bags and message bytes are made with rosbags' own writers and serialisers
(ROS 1 ``Writer`` and ``serialize_ros1``; ROS 2 ``Writer`` with sqlite3 and
mcap storage and ``serialize_cdr`` in both byte orders).  What the decoder
gives is compared, bit for bit, with rosbags' deserialisation followed by
``from_ros`` and ``ros_stamp``; what ``read_tf_bag`` gives with
``Frames.set_msg`` of every deserialised transform in bag order (names and
their order, parents, connectivity, every history, every present tf).  The
decoder is fuzzed with truncations and bit flips of real message bytes: it
returns or raises ``ValueError``, nothing else (the valgrind run of
tools/valgrind_core.sh checks it reads nothing outside its buffers).
"""

import math
import os

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ninpos import Frames, transforms
from ninpos._ros import RosMsgError, decode_tf_messages, from_ros
from ninpos.io import read_tf_bag, ros_stamp

rosbags = pytest.importorskip("rosbags", reason="needs rosbags (pip install 'ninpos[test-peers]')")
from rosbags.highlevel import AnyReader  # noqa: E402
from rosbags.rosbag1 import Writer as Writer1  # noqa: E402
from rosbags.rosbag2 import StoragePlugin  # noqa: E402
from rosbags.rosbag2 import Writer as Writer2  # noqa: E402
from rosbags.typesys import Stores, get_types_from_msg, get_typestore  # noqa: E402

T0 = 1_700_000_000
MT = "tf2_msgs/msg/TFMessage"
#: fuzz cases (tools/valgrind_core.sh lowers it: valgrind is ~50x slower)
FUZZ = int(os.environ.get("NINPOS_FUZZ_CASES", "3000"))
#: frames, parents before children in this order, so that no bag made here
#: has a cycle; "world" is the root, "map" is never a child (unconnected)
NAMES = ["map", "odom", "base", "arm", "hand", "cam", "laser", "imu"]


def typestore(ros1):
    ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    if ros1:
        defs = {}
        for name in (MT, "tf/msg/tfMessage"):
            defs.update(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", name))
        ts.register(defs)
    return ts


def tf_stamped(ts, parent, child, sec, ns, t, q, ros1):
    T = ts.types
    hdr = dict(stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=ns), frame_id=parent)
    if ros1:
        hdr["seq"] = 7
    return T["geometry_msgs/msg/TransformStamped"](
        header=T["std_msgs/msg/Header"](**hdr), child_frame_id=child,
        transform=T["geometry_msgs/msg/Transform"](
            translation=T["geometry_msgs/msg/Vector3"](x=t[0], y=t[1], z=t[2]),
            rotation=T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3])))


def scenario(rng, n_msgs=120):
    """[(topic, [(parent, child, sec, ns, t, q), ...]), ...]: several
    transforms a message, leading slashes, statics, re-parenting mid-bag,
    static and stamped transforms of one frame interleaved, duplicate and
    out-of-order stamps, unnormalised quaternions within tf2's tolerance."""
    usual = {c: NAMES[max(0, i - 1)] for i, c in enumerate(NAMES)}
    usual["odom"] = "world"
    msgs = []
    for k in range(n_msgs):
        static = rng.random() < 0.15
        items = []
        for _ in range(int(rng.integers(1, 6))):
            i = int(rng.integers(1, len(NAMES)))
            child = NAMES[i]
            if rng.random() < 0.1:          # re-parent under any earlier frame
                usual[child] = (["world"] + NAMES[:i])[int(rng.integers(0, i + 1))]
            parent = usual[child]
            slash = ["", "/"][int(rng.integers(0, 2))]
            sec = T0 + int(rng.integers(0, 30)) if rng.random() < 0.9 else T0 + k // 4
            ns = int(rng.integers(0, 4)) * 250_000_000 if rng.random() < 0.3 else \
                int(rng.integers(0, 1_000_000_000))
            q = Rotation.random(random_state=rng).as_quat() * (1 + rng.uniform(-4e-3, 4e-3))
            items.append((slash + parent, ["", "/"][int(rng.integers(0, 2))] + child,
                          sec, ns, rng.normal(size=3), q))
        msgs.append(("/tf_static" if static else "/tf", items))
    return msgs


def serialise(ts, items, ros1, little=True):
    msg = ts.types[MT](transforms=[tf_stamped(ts, *it, ros1) for it in items])
    if ros1:
        return bytes(ts.serialize_ros1(msg, MT))
    return bytes(ts.serialize_cdr(msg, MT, little_endian=little))


def write(path, msgs, *, ros1, storage="sqlite3", little=True, raw=None, msgtype=MT):
    """A bag of msgs (scenario()); raw: {k: bytes} replaces message k's bytes;
    msgtype: the connections' type (ROS 1 ``tf/msg/tfMessage`` has the same
    layout)."""
    ts = typestore(ros1)
    if ros1:
        writer = Writer1(path)
    else:
        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        writer = Writer2(path, version=9, storage_plugin=plugin)
    with writer:
        conns = {}
        for k, (topic, items) in enumerate(msgs):
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=ts)
            data = serialise(ts, items, ros1, little) if raw is None or k not in raw \
                else raw[k]
            writer.write(conns[topic], T0 * 1_000_000_000 + k, data)
    return path


def deserialised(path):
    """[(topic, rawdata, msg)] in bag order, by rosbags."""
    out = []
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as r:
        conns = [c for c in r.connections if c.topic in ("/tf", "/tf_static")]
        for conn, _, raw in r.messages(connections=conns):
            out.append((conn.topic, bytes(raw), r.deserialize(raw, conn.msgtype), not r.is2))
    return out


def sequential(path, frames=None):
    """The reference: set_msg of every deserialised transform, in bag order
    (with the cache_time rule of read_tf_bag for given frames)."""
    fr = Frames(cache_time=math.inf) if frames is None else frames
    for topic, _, msg, _ in deserialised(path):
        static = topic.endswith("_static")
        for tf in msg.transforms:
            c = tf.child_frame_id
            child = c[1:] if c.startswith("/") else c
            if frames is not None and not static and child in fr:
                fr[child].cache_time = math.inf
            cs = fr.set_msg(tf, static=static)
            if frames is not None and not static:
                cs.cache_time = math.inf
    return fr


def state(fr):
    out = []
    for name in fr:
        cs = fr[name]
        s, t = cs.history()
        out.append((name, fr.parent_of(name), fr.is_connected(name), s.tobytes(),
                    t.tobytes(), cs.tf.tobytes(), cs.cache_time))
    return out


def bag_path(tmp_path, kind):
    return tmp_path / {"ros1": "tf.bag", "sqlite3": "tf_db", "mcap": "tf_mcap"}[kind]


KINDS = ["ros1", "sqlite3", "mcap"]


# -- the decoder, message by message --------------------------------------------------

@pytest.mark.parametrize("kind, little", [("ros1", True), ("sqlite3", True),
                                         ("sqlite3", False), ("mcap", True)])
def test_decoder_is_rosbags_then_from_ros_bit_for_bit(tmp_path, kind, little):
    rng = np.random.default_rng(1)
    path = write(bag_path(tmp_path, kind), scenario(rng, 60), ros1=kind == "ros1",
                 storage=kind, little=little)
    read = deserialised(path)
    if kind != "ros1":
        assert all(raw[1] == (1 if little else 0) for _, raw, _, _ in read)   # the byte order
    raws = [raw for _, raw, _, _ in read]
    statics = [topic.endswith("_static") for topic, _, _, _ in read]
    msg, parent, child, stamps, tfs, names = decode_tf_messages(raws, statics,
                                                                kind == "ros1")
    i = 0
    seen = []
    for k, (_, _, m, _) in enumerate(read):
        for tf in m.transforms:
            assert msg[i] == k
            p, c = tf.header.frame_id, tf.child_frame_id
            p, c = p[1:] if p.startswith("/") else p, c[1:] if c.startswith("/") else c
            assert (names[parent[i]], names[child[i]]) == (p, c)
            seen += [x for x in (p, c) if x not in seen]
            assert tfs[i].tobytes() == from_ros(tf).tobytes()
            assert tfs[i].tobytes() == transforms.from_quaternion(
                [tf.transform.rotation.x, tf.transform.rotation.y, tf.transform.rotation.z,
                 tf.transform.rotation.w],
                [tf.transform.translation.x, tf.transform.translation.y,
                 tf.transform.translation.z]).tobytes()
            if statics[k]:
                assert math.isnan(stamps[i])
            else:
                s = tf.header.stamp
                assert stamps[i] == ros_stamp(s.sec, s.nanosec)
                assert stamps[i] == float(s.sec * 1_000_000_000 + s.nanosec) / 1e9
            i += 1
    assert i == len(msg) and names == seen
    # the rotations themselves, against SciPy
    np.testing.assert_allclose(
        tfs[:, :3, :3],
        Rotation.from_quat([[t.transform.rotation.x, t.transform.rotation.y,
                             t.transform.rotation.z, t.transform.rotation.w]
                            for _, _, m, _ in read for t in m.transforms]).as_matrix(),
        atol=1e-12)


def test_decoder_reads_the_signed_sec_and_big_stamps_as_rosbags():
    ts2, ts1 = typestore(False), typestore(True)
    items = [("a", "b", -5, 999_999_999, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]),
             ("a", "b", 2**31 - 1, 0, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0])]
    for ts, ros1 in ((ts2, False), (ts1, True)):
        raw = serialise(ts, items, ros1)
        back = ts.deserialize_ros1(raw, MT) if ros1 else ts.deserialize_cdr(raw, MT)
        stamps = decode_tf_messages([raw], [False], ros1)[3]
        assert list(stamps) == [ros_stamp(t.header.stamp.sec, t.header.stamp.nanosec)
                                for t in back.transforms]


def test_decoder_refuses_what_set_msg_refuses_naming_the_message():
    ts = typestore(False)
    good = serialise(ts, [("a", "b", T0, 0, [1.0, 2.0, 3.0], [0.0, 0.0, 0.0, 1.0])], False)
    cases = {
        "header.frame_id is empty": ("", "b", T0, 0, [0.0] * 3, [0.0, 0.0, 0.0, 1.0]),
        "child_frame_id is empty": ("a", "/", T0, 0, [0.0] * 3, [0.0, 0.0, 0.0, 1.0]),
        "translation.y is not finite": ("a", "b", T0, 0, [0.0, np.nan, np.inf],
                                        [0.0, 0.0, 0.0, 1.0]),
        "rotation.w is not finite": ("a", "b", T0, 0, [0.0] * 3, [0.0, 0.0, 0.0, np.inf]),
        "not a unit quaternion": ("a", "b", T0, 0, [0.0] * 3, [0.0, 0.0, 0.0, 1.1]),
        "nanosec must be in": ("a", "b", T0, 1_000_000_000, [0.0] * 3, [0.0, 0.0, 0.0, 1.0]),
    }
    for what, item in cases.items():
        bad = serialise(ts, [item], False)
        with pytest.raises(RosMsgError, match=what) as e:
            decode_tf_messages([good, good, bad, good], [False] * 4, False)
        assert e.value.index == 2 and not e.value.malformed
        # the same words as set_msg
        msg = ts.deserialize_cdr(bad, MT).transforms[0]
        with pytest.raises(ValueError, match=what):
            Frames().set_msg(msg)
    # a static transform's stamp is not read
    bad = serialise(ts, [cases["nanosec must be in"]], False)
    assert len(decode_tf_messages([bad], [True], False)[0]) == 1


def test_decoder_norm_rule_is_tf2s_summed_exactly():
    # quaternions whose squared norm is at the 1e-2 boundary: the sum must be
    # rounded once (math.fsum), as from_ros rounds it
    rng = np.random.default_rng(2)
    ts = typestore(False)
    raws, want = [], []
    for _ in range(400):
        q = rng.normal(size=4)
        q *= math.sqrt(rng.choice([1.01, 0.99]) / float(q @ q))
        q = [float(c) + float(rng.integers(-3, 4)) * math.ulp(float(c)) for c in q]
        raws.append(serialise(ts, [("a", "b", T0, 0, [0.0] * 3, q)], False))
        want.append(abs(math.fsum(c * c for c in q) - 1.0) <= 1e-2)
    for raw, ok in zip(raws, want, strict=True):
        if ok:
            decode_tf_messages([raw], [False], False)
        else:
            with pytest.raises(RosMsgError, match="unit quaternion"):
                decode_tf_messages([raw], [False], False)
    assert 50 < sum(want) < 350                    # both sides of the boundary were hit


def test_decoder_malformed_bytes_name_the_message():
    ts = typestore(False)
    good = serialise(ts, [("a", "b", T0, 0, [1.0, 2.0, 3.0], [0.0, 0.0, 0.0, 1.0])] * 3, False)
    cases = {"truncated": good[:-5], "encapsulation": b"\x01\x00" + good[2:],
             "count": good[:4] + b"\xff\xff\xff\x7f" + good[8:], "empty": b""}
    for what, bad in cases.items():
        with pytest.raises(RosMsgError) as e:
            decode_tf_messages([good, bad], [False, False], False)
        assert e.value.index == 1 and e.value.malformed, what
    # a malformed message is reported before a refused transform of an earlier one
    refused = serialise(ts, [("", "b", T0, 0, [0.0] * 3, [0.0, 0.0, 0.0, 1.0])], False)
    with pytest.raises(RosMsgError) as e:
        decode_tf_messages([refused, good[:-1]], [False, False], False)
    assert e.value.index == 1 and e.value.malformed
    with pytest.raises(RosMsgError):
        decode_tf_messages([good[:3]], [False], True)


def test_decoder_fuzz_returns_or_raises_value_error():
    rng = np.random.default_rng(3)
    seeds = []
    for ros1 in (True, False):
        ts = typestore(ros1)
        for n in (1, 3):
            items = [item for _, its in scenario(rng, 3) for item in its][:n]
            seeds.append((serialise(ts, items, ros1), ros1))
        seeds.append((serialise(typestore(False), items, False, little=False), False))
    decoded = 0
    for case in range(FUZZ):
        raw, ros1 = seeds[case % len(seeds)]
        b = bytearray(raw)
        if case % 3 == 0:
            b = b[: int(rng.integers(0, len(b)))]
        else:
            for _ in range(int(rng.integers(1, 4))):
                b[int(rng.integers(0, len(b)))] ^= 1 << int(rng.integers(0, 8))
        try:
            out = decode_tf_messages([bytes(b)], [bool(case % 2)], ros1)
        except ValueError:
            continue
        decoded += 1
        assert out[4].shape == (len(out[0]), 4, 4)
        assert np.isfinite(out[4]).all()
    assert decoded > 0


# -- read_tf_bag in bulk ----------------------------------------------------------------

@pytest.mark.parametrize("kind", KINDS)
def test_read_tf_bag_is_set_msg_of_every_transform(tmp_path, kind):
    rng = np.random.default_rng(4)
    path = write(bag_path(tmp_path, kind), scenario(rng), ros1=kind == "ros1", storage=kind)
    got = read_tf_bag(path)
    want = sequential(path)
    assert state(got) == state(want)
    assert any(len(got[n].history()[0]) == 0 for n in got if n != "world")   # statics


def test_read_tf_bag_ros1_tf_tfmessage(tmp_path):
    rng = np.random.default_rng(12)
    path = write(tmp_path / "old.bag", scenario(rng, 40), ros1=True, msgtype="tf/msg/tfMessage")
    assert state(read_tf_bag(path)) == state(sequential(path))


def test_read_tf_bag_big_endian_cdr(tmp_path):
    rng = np.random.default_rng(5)
    path = write(tmp_path / "be", scenario(rng, 40), ros1=False, little=False)
    assert state(read_tf_bag(path)) == state(sequential(path))


def test_read_tf_bag_reparenting_and_static_stamped_interleaving(tmp_path):
    z = [0.0, 0.0, 0.0]
    one = [0.0, 0.0, 0.0, 1.0]
    msgs = [("/tf", [("odom", "base", T0 + 2, 0, [1.0, 0, 0], one)]),
            ("/tf_static", [("odom", "base", T0, 0, [2.0, 0, 0], one)]),  # present, not history
            ("/tf", [("odom", "base", T0 + 1, 0, [3.0, 0, 0], one)]),     # older: present stays
            ("/tf", [("odom", "base", T0 + 3, 0, [4.0, 0, 0], one),
                     ("map", "odom", T0, 0, z, one)]),                    # map: unconnected
            ("/tf", [("world", "base", T0 + 4, 0, [5.0, 0, 0], one)]),    # re-parent: cleared
            ("/tf", [("world", "base", T0 + 3, 0, [6.0, 0, 0], one)]),
            ("/tf_static", [("base", "cam", T0, 0, z, one)]),
            ("/tf", [("odom", "base", T0 + 9, 0, [7.0, 0, 0], one)]),     # and back
            ("/tf_static", [("odom", "base", T0, 0, [8.0, 0, 0], one)]),
            ("/tf", [("world", "map", T0 + 1, 0, z, one)])]               # map connected
    for kind in ("ros1", "sqlite3"):
        path = write(bag_path(tmp_path, kind), msgs, ros1=kind == "ros1")
        got = read_tf_bag(path)
        assert state(got) == state(sequential(path))
        assert got.names == ["world", "map", "odom", "base", "cam"]   # map is odom's parent
        assert list(got["base"].history()[0]) == [T0 + 9.0]
        assert got["base"].tf[0, 3] == 8.0 and got.is_connected("map")


def test_read_tf_bag_into_given_frames(tmp_path):
    rng = np.random.default_rng(6)
    path = write(tmp_path / "given", scenario(rng, 60), ros1=False)

    def given():
        fr = Frames(cache_time=2.0)
        fr.add("odom", "world", transforms.translation([1.0, 0.0, 0.0]))
        fr.set("base", "odom", np.eye(4), stamp=float(T0 + 100))   # newer than the bag
        fr.set("arm", "hand", np.eye(4))                           # "hand": unconnected
        fr.add("extra", "world")
        return fr
    got = given()
    assert read_tf_bag(path, frames=got) is got
    assert state(got) == state(sequential(path, given()))
    assert got["extra"].cache_time == 2.0 and got["base"].cache_time == math.inf


@pytest.mark.parametrize("kind", ["ros1", "sqlite3"])
def test_read_tf_bag_refusals_change_nothing(tmp_path, kind):
    one = [0.0, 0.0, 0.0, 1.0]
    z = [0.0, 0.0, 0.0]
    ok = ("/tf", [("odom", "base", T0, 0, z, one)])
    bad = {"cycle": ("/tf", [("base", "odom", T0, 0, z, one)]),
           "root frame": ("/tf", [("odom", "world", T0, 0, z, one)]),
           "own parent": ("/tf", [("base", "/base", T0, 0, z, one)]),
           "empty": ("/tf", [("odom", "", T0, 0, z, one)]),
           "unit quaternion": ("/tf", [("odom", "cam", T0, 0, z, [0.0, 0.0, 0.0, 2.0])])}
    for what, msg in bad.items():
        path = write(tmp_path / f"{what.replace(' ', '_')}{kind}.bag"
                     if kind == "ros1" else tmp_path / f"{what.replace(' ', '_')}",
                     [ok, ok, msg, ok], ros1=kind == "ros1")
        fr = Frames()
        fr.add("odom", "world")
        before = state(fr)
        with pytest.raises(ValueError, match=what) as e:
            read_tf_bag(path, frames=fr)
        assert str(path) in str(e.value) and "message 2 on '/tf'" in str(e.value)
        assert state(fr) == before
        with pytest.raises(ValueError, match=what):     # set_msg refuses it too
            sequential(path)


def test_read_tf_bag_malformed_message_names_path_and_index(tmp_path):
    rng = np.random.default_rng(7)
    msgs = scenario(rng, 5)
    ts = typestore(False)
    raw = serialise(ts, msgs[3][1], False)
    path = write(tmp_path / "bad", msgs, ros1=False, raw={3: raw[:-9]})
    fr = Frames()
    with pytest.raises(ValueError, match="message 3 on") as e:
        read_tf_bag(path, frames=fr)
    assert str(path) in str(e.value) and "not a readable ROS bag" in str(e.value)
    assert fr.names == ["world"]


def test_read_tf_bag_other_type_on_a_named_topic(tmp_path):
    ts = typestore(False)
    path = tmp_path / "mixed"
    with Writer2(path, version=9) as w:
        c = w.add_connection("/tf", MT, typestore=ts)
        w.write(c, 1, serialise(ts, [("a", "b", T0, 0, [0.0] * 3, [0.0, 0.0, 0.0, 1.0])],
                                False))
        s = w.add_connection("/chatter", "std_msgs/msg/String", typestore=ts)
        w.write(s, 2, bytes(ts.serialize_cdr(ts.types["std_msgs/msg/String"](data="x"),
                                             "std_msgs/msg/String")))
    fr = Frames()
    fr.add("a", "world")
    before = state(fr)
    with pytest.raises(ValueError, match="'/chatter' holds std_msgs/msg/String") as e:
        read_tf_bag(path, topics=["/tf", "/chatter"], frames=fr)
    assert str(path) in str(e.value)
    assert state(fr) == before
    assert read_tf_bag(path, topics=["/tf"]).names == ["world", "a", "b"]
