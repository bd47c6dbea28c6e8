"""The FBX node tree: binary encoding and decoding, and decoding of ASCII FBX.

An FBX file, binary or ASCII, is a tree of nodes, each a name, a list of
typed property values and an optional list of child nodes. This module knows
only that layer (no scene semantics): :func:`encode` writes FBX 7.4 binary,
:func:`parse` reads binary (7.x, 32- or 64-bit records) or ASCII text.

Value types on encoding: ``bool`` -> C, :class:`I32` -> I, ``int`` -> L
(int64), ``float`` -> D, ``str`` -> S (UTF-8), ``bytes`` -> R, and numpy
arrays by dtype (float32 f, float64 d, int32 i, int64 l, bool b). Decoding
gives plain Python numbers, ``str`` for S (undecodable bytes escaped), and
numpy arrays.
"""

import re
import struct
import zlib
from dataclasses import dataclass

import numpy as np

from .. import limits

BINARY_MAGIC = b"Kaydara FBX Binary  \x00\x1a\x00"
VERSION = 7400
# The FBX SDK checks the file id against the creation time; this pair, with the
# footer id, is the one every known writer uses for a fixed 1970 timestamp.
FILE_ID = b"\x28\xb3\x2a\xeb\xb6\x24\xcc\xc2\xbf\xc8\xb0\x2a\xa9\x2b\xfc\xf1"
CREATION_TIME = "1970-01-01 10:00:00:000"
FOOTER_ID = b"\xfa\xbc\xab\x09\xd0\xc8\xd4\x66\xb1\x76\xfb\x83\x1c\xf7\x26\x7e"
FOOTER_MAGIC = b"\xf8\x5a\x8c\x6a\xde\xf5\xd9\x7e\xec\xe9\x0c\xe3\x75\x8f\x29\x0b"
# Arrays larger than this are zlib-compressed, as the FBX SDK does.
COMPRESS_ABOVE = 128

_ARRAY_CODES = {np.dtype("<f4"): b"f", np.dtype("<f8"): b"d", np.dtype("<i4"): b"i",
                np.dtype("<i8"): b"l", np.dtype("bool"): b"b"}
_ARRAY_DTYPES = {b"f": "<f4", b"d": "<f8", b"i": "<i4", b"l": "<i8", b"b": "u1"}
_SCALARS = {b"Y": "<h", b"C": "<?", b"I": "<i", b"F": "<f", b"D": "<d", b"L": "<q"}


class FBXFormatError(ValueError):
    """Bytes that are not a well-formed FBX tree (the message says where)."""


class I32(int):
    """An integer to be stored as FBX int32 (I) rather than int64 (L)."""


@dataclass
class Node:
    """One FBX node. ``children`` None means no nested block at all; [] an empty ``{}``."""

    name: str
    props: list
    children: list | None = None

    def find(self, name: str) -> "Node | None":
        """The first child called ``name``, or None."""
        return next((c for c in self.children or () if c.name == name), None)

    def find_all(self, name: str) -> list:
        """Every child called ``name``."""
        return [c for c in self.children or () if c.name == name]


def properties70(node: Node | None) -> dict:
    """The ``P`` entries of a node's ``Properties70`` block: name -> list of values after the 4 header fields."""
    block = node.find("Properties70") if node is not None else None
    if block is None:
        return {}
    return {p.props[0]: p.props[4:] for p in block.find_all("P") if p.props}


# ----------------------------------------------------------------------------- encoding


def encode(roots: list) -> bytes:
    """The FBX 7.4 binary file holding the top-level nodes ``roots``."""
    out = bytearray(BINARY_MAGIC + struct.pack("<I", VERSION))
    for node in roots:
        _encode_node(node, out)
    out += b"\0" * 13  # the top-level list ends with a null record
    out += FOOTER_ID + b"\0" * 4
    out += b"\0" * (16 - len(out) % 16)  # align to 16, a full 16 when already aligned
    out += struct.pack("<I", VERSION) + b"\0" * 120 + FOOTER_MAGIC
    return bytes(out)


def _encode_node(node: Node, out: bytearray) -> None:
    start = len(out)
    name = node.name.encode("utf-8")
    props = b"".join(_encode_value(v) for v in node.props)
    out += struct.pack("<III", 0, len(node.props), len(props))
    out += struct.pack("<B", len(name)) + name + props
    if node.children is not None:
        for child in node.children:
            _encode_node(child, out)
        out += b"\0" * 13
    struct.pack_into("<I", out, start, len(out))


def _encode_value(v) -> bytes:
    if isinstance(v, bool):
        return b"C" + struct.pack("<?", v)
    if isinstance(v, I32):
        return b"I" + struct.pack("<i", v)
    if isinstance(v, int):
        return b"L" + struct.pack("<q", v)
    if isinstance(v, float):
        return b"D" + struct.pack("<d", v)
    if isinstance(v, str):
        data = v.encode("utf-8")
        return b"S" + struct.pack("<I", len(data)) + data
    if isinstance(v, bytes):
        return b"R" + struct.pack("<I", len(v)) + v
    if isinstance(v, np.ndarray):
        code = _ARRAY_CODES[v.dtype.newbyteorder("<") if v.dtype.kind != "b" else v.dtype]
        raw = np.ascontiguousarray(v.ravel(), dtype=_ARRAY_DTYPES[code]).tobytes()
        encoding = 0
        if len(raw) > COMPRESS_ABOVE:
            raw, encoding = zlib.compress(raw, 6), 1
        return code + struct.pack("<III", v.size, encoding, len(raw)) + raw
    raise TypeError(f"no FBX type for {type(v).__name__}")


# ----------------------------------------------------------------------------- decoding


def parse(data: bytes) -> Node:
    """The tree of an FBX file (binary or ASCII) under a nameless root node.

    Untrusted files are bounded: node blocks nest at most
    :data:`stepcli.limits.FBX_NESTING` deep, and the arrays of a binary file
    may decode to at most :data:`stepcli.limits.FBX_INFLATE` times the file's
    size (checked on each array's declared length, before inflating it).
    """
    if data.startswith(BINARY_MAGIC[:18]):
        return Node("", [], _parse_binary(data))
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise FBXFormatError("neither binary FBX nor UTF-8 text") from None
    return Node("", [], _parse_ascii(text))


def _parse_binary(data: bytes) -> list:
    if len(data) < 27:
        raise FBXFormatError("truncated header")
    version = struct.unpack_from("<I", data, 23)[0]
    wide = version >= 7500  # FBX 2016 widened the record header to 64-bit offsets
    head = struct.Struct("<QQQ" if wide else "<III")
    null = head.size + 1
    budget = _Budget(int(limits.FBX_INFLATE.value() * len(data)), len(data))
    nodes, pos = [], 27
    while True:
        node, pos = _parse_binary_node(data, pos, head, null, budget, 1)
        if node is None:
            return nodes
        nodes.append(node)


class _Budget:
    """Bytes the arrays of one file may still decode to."""

    def __init__(self, left: int, file_size: int):
        self.left, self.file_size = left, file_size

    def take(self, amount: int, pos: int) -> None:
        if amount > self.left:
            raise FBXFormatError(limits.FBX_INFLATE.exceeded(
                f"the array at byte {pos} would make the arrays decode to more than "
                f"{limits.number(limits.FBX_INFLATE.value())} times the file's {limits.number(self.file_size)} bytes"))
        self.left -= amount


def _parse_binary_node(data, pos, head, null, budget, depth):
    if pos + null > len(data):
        raise FBXFormatError(f"truncated node record at byte {pos}")
    end, count, plen = head.unpack_from(data, pos)
    if end == 0:
        return None, pos + null
    if end > len(data) or end <= pos:
        raise FBXFormatError(f"node at byte {pos} ends outside the file")
    if depth > limits.FBX_NESTING:
        raise FBXFormatError(f"nodes nested more than {limits.FBX_NESTING} deep at byte {pos}")
    pos += head.size
    name_len = data[pos]
    name = data[pos + 1: pos + 1 + name_len].decode("utf-8", "surrogateescape")
    pos += 1 + name_len
    props_end = pos + plen
    props = []
    for _ in range(count):
        value, pos = _parse_binary_value(data, pos, budget)
        props.append(value)
    if pos != props_end:
        raise FBXFormatError(f"node '{name}' property list length mismatch")
    children = None
    if pos < end:
        children = []
        while True:
            child, pos = _parse_binary_node(data, pos, head, null, budget, depth + 1)
            if child is None:
                break
            children.append(child)
        if pos != end:
            raise FBXFormatError(f"node '{name}' children overrun its record")
    return Node(name, props, children), end


def _parse_binary_value(data, pos, budget):
    code = data[pos:pos + 1]
    pos += 1
    if code in _SCALARS:
        fmt = _SCALARS[code]
        return struct.unpack_from(fmt, data, pos)[0], pos + struct.calcsize(fmt)
    if code in (b"S", b"R"):
        n = struct.unpack_from("<I", data, pos)[0]
        raw = data[pos + 4: pos + 4 + n]
        value = raw.decode("utf-8", "surrogateescape") if code == b"S" else bytes(raw)
        return value, pos + 4 + n
    if code in _ARRAY_DTYPES:
        length, encoding, size = struct.unpack_from("<III", data, pos)
        raw = data[pos + 12: pos + 12 + size]
        declared = length * np.dtype(_ARRAY_DTYPES[code]).itemsize
        budget.take(declared, pos)
        if encoding == 1:
            try:
                inflater = zlib.decompressobj()
                raw = inflater.decompress(raw, declared)  # never more than declared
            except zlib.error:
                raise FBXFormatError(f"corrupt compressed array at byte {pos}") from None
        elif encoding != 0:
            raise FBXFormatError(f"unknown array encoding {encoding} at byte {pos}")
        if len(raw) != declared:
            raise FBXFormatError(f"array at byte {pos} holds {len(raw)} bytes, not the {declared} declared")
        array = np.frombuffer(raw, dtype=_ARRAY_DTYPES[code], count=length)
        return (array.astype(bool) if code == b"b" else array.copy()), pos + 12 + size
    raise FBXFormatError(f"unknown property type {code!r} at byte {pos - 1}")


_TOKEN = re.compile(
    r'\s*(?:(;[^\n]*)|("(?:[^"]|"")*")|([A-Za-z_][\w|]*)\s*:|(\{)|(\})|(,)'
    r'|\*(\d+)|([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)|([A-Za-z_]\w*))'
)


def _parse_ascii(text: str) -> list:
    """Parse ASCII FBX: ``Name: value, value { ... }``, ``;`` comments, ``Name: *N { a: v, ... }`` arrays.

    An array node gets its values as one numpy array property, as in binary files.
    """
    stack = [Node("", [], [])]
    current = None  # the node whose values are being read
    arrays = set()  # ids of nodes declared with *N
    pos = 0
    while True:
        m = _TOKEN.match(text, pos)
        if m is None:
            if text[pos:].strip():
                raise FBXFormatError(f"unexpected text on line {text.count(chr(10), 0, pos) + 1}")
            break
        pos = m.end()
        comment, string, key, open_, close, _, count, number, word = m.groups()
        if comment:
            continue
        if key is not None:
            parent = stack[-1]
            if key == "a" and id(parent) in arrays:
                current = parent  # the values of "a:" are the array's own
            else:
                current = Node(key, [])
                parent.children.append(current)
        elif count is not None and current is not None:
            arrays.add(id(current))
        elif open_:
            if current is None:
                raise FBXFormatError(f"'{{' without a node on line {text.count(chr(10), 0, pos) + 1}")
            if len(stack) > limits.FBX_NESTING:
                raise FBXFormatError(f"nodes nested more than {limits.FBX_NESTING} deep on line "
                                     f"{text.count(chr(10), 0, pos) + 1}")
            current.children = []
            stack.append(current)
            current = None
        elif close:
            if len(stack) == 1:
                raise FBXFormatError(f"unmatched '}}' on line {text.count(chr(10), 0, pos) + 1}")
            node = stack.pop()
            if id(node) in arrays:
                node.props, node.children = [np.array(node.props, dtype=float)], None
            current = None
        elif current is not None:
            if string is not None:
                current.props.append(string[1:-1].replace('""', '"').replace("&quot;", '"'))
            elif number is not None:
                current.props.append(float(number) if re.search(r"[.eE]", number) else int(number))
            elif word is not None:
                current.props.append(word)
    if len(stack) != 1:
        raise FBXFormatError("file ends inside a '{' block")
    return stack[0].children
