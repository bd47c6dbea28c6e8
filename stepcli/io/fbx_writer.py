"""A Motion as an FBX 7.4 binary scene: LimbNode models with baked Euler curves.

Scene layout (what :mod:`stepcli.io.fbx_reader` and other FBX readers see):

* GlobalSettings: Y-up, right-handed (front +Z, coord +X), ``UnitScaleFactor``
  = centimetres per file unit (the Motion's units are taken as they are; the
  caller says what they are, 1.0 = cm), and the frame rate: a standard FBX
  time mode when the BVH frame time is one rounded (0.033333 s is 30 fps),
  else the custom mode with ``CustomFrameRate`` = 1 / frame time.
* One ``LimbNode`` model per joint, roots under the scene root. Its rest
  ``Lcl Translation`` is the joint's offset, rest rotation identity, scale 1,
  no pre/post rotation, so rest pose = BVH rest pose. ``RotationOrder`` is the
  joint's BVH channel order read backwards (BVH ``ZXY`` means R = Rz Rx Ry,
  which FBX calls ``YXZ``: Y applied first), so the Euler curves carry the
  BVH angles unchanged. A user property ``BVHChannels`` keeps the exact BVH
  channel list so a BVH written from the FBX has the source's layout.
* An ``End Site`` becomes a leaf LimbNode ``<joint>_end`` (Blender's name for
  leaf bones), without animation.
* One animation stack and layer; a joint with position channels gets a
  translation curve node, one with rotation channels a rotation curve node,
  each with X/Y/Z curves keyed on every frame (linear, float32 values as in
  every FBX writer, times in FBX ticks from 0).
"""

import numpy as np

from ..body.motion import POSITION_CHANNELS, Motion
from ..errors import StepcliError, quoted
from . import bvh
from .fbx_tree import CREATION_TIME, FILE_ID, I32, VERSION, Node

TICKS_PER_SECOND = 46_186_158_000
# FBX time modes with a fixed rate (FbxTime::EMode); 14 is "custom".
TIME_MODES = {120.0: 1, 100.0: 2, 60.0: 3, 50.0: 4, 48.0: 5, 30.0: 6, 30.0 / 1.001: 9,
              25.0: 10, 24.0: 11, 24.0 / 1.001: 13, 96.0: 15, 72.0: 16, 60.0 / 1.001: 17}
CUSTOM_TIME_MODE = 14
# A frame time within this relative distance of a standard rate's is that rate
# written with fewer digits (BVH files round 1/30 s to 0.033333 or 0.0333333).
RATE_TOLERANCE = 2e-5
# FbxNode::EFbxRotationOrder values, by FBX name (first letter = applied first).
ROTATION_ORDERS = {"XYZ": 0, "XZY": 1, "YZX": 2, "YXZ": 3, "ZXY": 4, "ZYX": 5}
LINEAR_KEY = 0x00000004  # FbxAnimCurveDef::eInterpolationLinear
END_SUFFIX = "_end"


def frame_rate(frame_time: float) -> tuple:
    """(frames per second, FBX time mode) for a frame time in seconds."""
    fps = 1.0 / frame_time
    for rate, mode in TIME_MODES.items():
        if abs(fps / rate - 1.0) < RATE_TOLERANCE:
            return rate, mode
    return fps, CUSTOM_TIME_MODE


def key_times(num_frames: int, fps: float) -> np.ndarray:
    """FBX times (ticks, int64) of frames 0 .. num_frames-1."""
    return np.round(np.arange(num_frames) * (TICKS_PER_SECOND / fps)).astype(np.int64)


def fbx_rotation_order(bvh_order: str) -> int:
    """FBX RotationOrder enum for a BVH channel order such as ``"ZXY"`` (XYZ when there is none)."""
    return ROTATION_ORDERS[bvh_order[::-1]] if bvh_order else 0


class _Ids:
    """Deterministic object ids (FBX needs unique int64 ids; 0 is the scene root)."""

    def __init__(self):
        self.next = 1_000_000

    def __call__(self) -> int:
        self.next += 1
        return self.next


def _p(name, type_, label, flags, *values) -> Node:
    return Node("P", [name, type_, label, flags, *values])


def _props(*entries) -> Node:
    return Node("Properties70", [], list(entries))


def build(motion: Motion, unit_scale: float = 1.0, take: str = "Take 001") -> list:
    """The top-level FBX nodes of a motion; ``unit_scale`` is centimetres per file unit."""
    sk = motion.skeleton
    values = bvh.channel_values(motion)
    bvh.check_writable(motion, values, "FBX")  # values the reader (and float32 keys) would not give back
    for name in sk.names:
        if "\x00" in name:  # FBX separates a name from its class with NUL, SOH
            raise StepcliError(f"cannot write FBX: the joint name {quoted(name)} holds a NUL character")
    fps, mode = frame_rate(motion.frame_time)
    times = key_times(motion.num_frames, fps)
    stop = int(times[-1])
    column = np.cumsum([0] + [len(c) for c in sk.channels])
    ids = _Ids()
    objects, connections = [], []
    counts = {"Model": 0, "NodeAttribute": 0, "AnimationCurveNode": 0, "AnimationCurve": 0}

    stack_id, layer_id = ids(), ids()
    span = (_p("LocalStart", "KTime", "Time", "", 0), _p("LocalStop", "KTime", "Time", "", stop),
            _p("ReferenceStart", "KTime", "Time", "", 0), _p("ReferenceStop", "KTime", "Time", "", stop))
    objects.append(Node("AnimationStack", [stack_id, f"{take}\x00\x01AnimStack", ""], [_props(*span)]))
    objects.append(Node("AnimationLayer", [layer_id, "BaseLayer\x00\x01AnimLayer", ""], []))
    connections.append(Node("C", ["OO", layer_id, stack_id]))

    size = _bone_size(motion)
    names = set(sk.names)
    model_ids = []
    for j, name in enumerate(sk.names):
        chans = sk.channels[j]
        order = sk.rotation_order(j)
        animated_t, animated_r = sk.has_position(j), bool(order)
        model = _model(ids, objects, connections, counts, name, sk.offsets[j], fbx_rotation_order(order),
                       size, animated_t, animated_r, " ".join(chans))
        model_ids.append(model)
        parent = 0 if sk.parents[j] < 0 else model_ids[sk.parents[j]]
        connections.append(Node("C", ["OO", model, parent]))
        cols = {c: column[j] + k for k, c in enumerate(chans)}
        if animated_t:
            curves = values[:, [cols[c] for c in POSITION_CHANNELS]]
            _curve_node(ids, objects, connections, counts, "T", "Lcl Translation", model, layer_id, times, curves)
        if animated_r:
            curves = values[:, [cols[a + "rotation"] for a in "XYZ"]]
            _curve_node(ids, objects, connections, counts, "R", "Lcl Rotation", model, layer_id, times, curves)
        if sk.end_sites[j] is not None:
            end_name = name + END_SUFFIX
            while end_name in names:
                end_name += "_"
            names.add(end_name)
            end = _model(ids, objects, connections, counts, end_name, sk.end_sites[j], 0, size, False, False, "")
            connections.append(Node("C", ["OO", end, model]))

    definitions = [Node("Version", [I32(100)]), Node("Count", [I32(sum(counts.values()) + 3)]),
                   Node("ObjectType", ["GlobalSettings"], [Node("Count", [I32(1)])]),
                   Node("ObjectType", ["AnimationStack"], [Node("Count", [I32(1)])]),
                   Node("ObjectType", ["AnimationLayer"], [Node("Count", [I32(1)])])]
    definitions += [Node("ObjectType", [kind], [Node("Count", [I32(n)])]) for kind, n in counts.items()]
    return [
        _header(),
        Node("FileId", [FILE_ID]),
        Node("CreationTime", [CREATION_TIME]),
        Node("Creator", ["stepcli"]),
        _global_settings(unit_scale, fps, mode, stop),
        Node("Documents", [], [Node("Count", [I32(1)]), Node("Document", [ids(), "Scene", "Scene"], [
            _props(_p("SourceObject", "object", "", ""), _p("ActiveAnimStackName", "KString", "", "", take)),
            Node("RootNode", [0])])]),
        Node("References", [], []),
        Node("Definitions", [], definitions),
        Node("Objects", [], objects),
        Node("Connections", [], connections),
        Node("Takes", [], [Node("Current", [take]), Node("Take", [take], [
            Node("FileName", [take.replace(" ", "_") + ".tak"]),
            Node("LocalTime", [0, stop]), Node("ReferenceTime", [0, stop])])]),
    ]


def _header() -> Node:
    stamp = [Node(k, [I32(v)]) for k, v in (("Version", 1000), ("Year", 1970), ("Month", 1), ("Day", 1),
                                             ("Hour", 10), ("Minute", 0), ("Second", 0), ("Millisecond", 0))]
    return Node("FBXHeaderExtension", [], [
        Node("FBXHeaderVersion", [I32(1003)]), Node("FBXVersion", [I32(VERSION)]),
        Node("EncryptionType", [I32(0)]), Node("CreationTimeStamp", [], stamp), Node("Creator", ["stepcli"])])


def _global_settings(unit_scale, fps, mode, stop) -> Node:
    axes = [("UpAxis", 1), ("UpAxisSign", 1), ("FrontAxis", 2), ("FrontAxisSign", 1),
            ("CoordAxis", 0), ("CoordAxisSign", 1), ("OriginalUpAxis", 1), ("OriginalUpAxisSign", 1)]
    return Node("GlobalSettings", [], [Node("Version", [I32(1000)]), _props(
        *(_p(k, "int", "Integer", "", I32(v)) for k, v in axes),
        _p("UnitScaleFactor", "double", "Number", "", float(unit_scale)),
        _p("OriginalUnitScaleFactor", "double", "Number", "", float(unit_scale)),
        _p("TimeMode", "enum", "", "", I32(mode)),
        _p("TimeProtocol", "enum", "", "", I32(2)),
        _p("SnapOnFrameMode", "enum", "", "", I32(0)),
        _p("TimeSpanStart", "KTime", "Time", "", 0),
        _p("TimeSpanStop", "KTime", "Time", "", stop),
        _p("CustomFrameRate", "double", "Number", "", float(fps)),
    )])


def _model(ids, objects, connections, counts, name, offset, order, size, animated_t, animated_r, channels):
    model, attr = ids(), ids()
    props = [
        _p("RotationOrder", "enum", "", "", I32(order)),
        _p("RotationActive", "bool", "", "", I32(1)),  # the FBX SDK ignores RotationOrder without it
        _p("InheritType", "enum", "", "", I32(1)),
        _p("DefaultAttributeIndex", "int", "Integer", "", I32(0)),
        _p("Lcl Translation", "Lcl Translation", "", "A+" if animated_t else "A", *map(float, offset)),
        _p("Lcl Rotation", "Lcl Rotation", "", "A+" if animated_r else "A", 0.0, 0.0, 0.0),
        _p("Lcl Scaling", "Lcl Scaling", "", "A", 1.0, 1.0, 1.0),
    ]
    if channels:
        props.append(_p("BVHChannels", "KString", "", "U", channels))
    objects.append(Node("NodeAttribute", [attr, f"{name}\x00\x01NodeAttribute", "LimbNode"], [
        _props(_p("Size", "double", "Number", "", size)), Node("TypeFlags", ["Skeleton"])]))
    objects.append(Node("Model", [model, f"{name}\x00\x01Model", "LimbNode"], [
        Node("Version", [I32(232)]), _props(*props), Node("Shading", [True]), Node("Culling", ["CullingOff"])]))
    connections.append(Node("C", ["OO", attr, model]))
    counts["Model"] += 1
    counts["NodeAttribute"] += 1
    return model


def _curve_node(ids, objects, connections, counts, short, prop, model, layer, times, curves):
    """An X/Y/Z curve node on ``prop`` of ``model``; ``curves`` (F, 3) values in X, Y, Z order."""
    node = ids()
    objects.append(Node("AnimationCurveNode", [node, f"{short}\x00\x01AnimCurveNode", ""], [_props(
        *(_p(f"d|{a}", "Number", "", "A", float(curves[0, k])) for k, a in enumerate("XYZ")))]))
    connections.append(Node("C", ["OO", node, layer]))
    connections.append(Node("C", ["OP", node, model, prop]))
    for k, axis in enumerate("XYZ"):
        curve = ids()
        objects.append(Node("AnimationCurve", [curve, "\x00\x01AnimCurve", ""], [
            Node("Default", [float(curves[0, k])]),
            Node("KeyVer", [I32(4008)]),
            Node("KeyTime", [times]),
            Node("KeyValueFloat", [curves[:, k].astype(np.float32)]),
            Node("KeyAttrFlags", [np.array([LINEAR_KEY], dtype=np.int32)]),
            Node("KeyAttrDataFloat", [np.zeros(4, dtype=np.float32)]),
            Node("KeyAttrRefCount", [np.array([len(times)], dtype=np.int32)]),
        ]))
        connections.append(Node("C", ["OP", curve, node, f"d|{axis}"]))
    counts["AnimationCurveNode"] += 1
    counts["AnimationCurve"] += 3


def _bone_size(motion: Motion) -> float:
    """A display size for bones: the median non-zero offset length (file units)."""
    lengths = np.linalg.norm(motion.skeleton.offsets, axis=1)
    lengths = lengths[lengths > 0]
    return float(np.median(lengths)) if lengths.size else 1.0
