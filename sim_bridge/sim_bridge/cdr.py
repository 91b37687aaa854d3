"""Fast XCDR1 (plain CDR, little endian) codec for the message classes of ``sim_bridge.msgs``.

cyclonedds' Python serializer walks a generic machine per member and costs ~25 us per Transition;
the bridge's step loop is dominated by it. This codec compiles one flat plan per class and packs
float64 sequences with numpy, giving the same bytes (``tests/test_msgs.py`` checks it against both
cyclonedds and rosbags for every message type). Alignment counts from the start of the body, after
the 4-byte encapsulation header, as CDR requires.
"""

import struct

import numpy as np
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float64, int32, sequence, uint32, uint64

ENCAPSULATION_CDR_LE = b"\x00\x01\x00\x00"

_SCALARS = {
    bool: ("?", 1),
    int32: ("<i", 4),
    uint32: ("<I", 4),
    uint64: ("<Q", 8),
    float64: ("<d", 8),
}
_U32 = struct.Struct("<I")


def _pad(buffer: bytearray, alignment: int) -> None:
    # len(buffer) includes the 4-byte header, which is itself 4-aligned.
    misalignment = (len(buffer) - 4) % alignment
    if misalignment:
        buffer.extend(b"\0" * (alignment - misalignment))


def _plan(cls: type[IdlStruct]) -> list:
    """(name, kind, detail) per leaf member, nested structs flattened into dotted paths."""
    plan = []
    for name, annotation in cls.__annotations__.items():
        if isinstance(annotation, type) and issubclass(annotation, IdlStruct):
            plan.append((name, "struct", annotation))
        elif annotation is str:
            plan.append((name, "string", None))
        elif annotation == sequence[float64]:
            plan.append((name, "float64[]", None))
        elif annotation == sequence[str]:
            plan.append((name, "string[]", None))
        else:
            for scalar, (fmt, size) in _SCALARS.items():
                if annotation == scalar:
                    plan.append((name, "scalar", (struct.Struct(fmt), size)))
                    break
            else:
                raise TypeError(f"{cls.__name__}.{name}: member type {annotation!r} is not supported")
    return plan


_PLANS: dict[type, list] = {}


def _plan_of(cls: type) -> list:
    plan = _PLANS.get(cls)
    if plan is None:
        plan = _PLANS[cls] = _plan(cls)
    return plan


def _write_string(buffer: bytearray, text: str) -> None:
    data = text.encode("utf-8")
    _pad(buffer, 4)
    buffer += _U32.pack(len(data) + 1)
    buffer += data
    buffer += b"\0"


def _encode_into(buffer: bytearray, message) -> None:
    for name, kind, detail in _plan_of(type(message)):
        value = getattr(message, name)
        if kind == "scalar":
            packer, size = detail
            _pad(buffer, size)
            buffer += packer.pack(value)
        elif kind == "float64[]":
            array = np.asarray(value, dtype="<f8")
            _pad(buffer, 4)
            buffer += _U32.pack(array.size)
            if array.size:
                _pad(buffer, 8)
                buffer += array.tobytes()
        elif kind == "string":
            _write_string(buffer, value)
        elif kind == "string[]":
            _pad(buffer, 4)
            buffer += _U32.pack(len(value))
            for text in value:
                _write_string(buffer, text)
        else:
            _encode_into(buffer, value)


def encode(message) -> bytes:
    """The serialized message with its encapsulation header (what goes on the wire / in a bag)."""
    buffer = bytearray(ENCAPSULATION_CDR_LE)
    _encode_into(buffer, message)
    return bytes(buffer)


def encode_payload(message) -> bytes:
    """``encode``'s bytes padded with zeros to a multiple of 4, as a DDS writer sends them (what
    cyclonedds' DataWriter.write does; the rclpy transport's serialized messages are the same)."""
    buffer = bytearray(ENCAPSULATION_CDR_LE)
    _encode_into(buffer, message)
    buffer.extend(b"\0" * (-len(buffer) % 4))
    return bytes(buffer)


class DecodeError(ValueError):
    pass


def _align(offset: int, alignment: int) -> int:
    misalignment = (offset - 4) % alignment
    return offset + (alignment - misalignment if misalignment else 0)


def _read_string(data: bytes, offset: int) -> tuple[str, int]:
    offset = _align(offset, 4)
    (length,) = _U32.unpack_from(data, offset)
    offset += 4
    if length == 0 or offset + length > len(data):
        raise DecodeError(f"string length {length} at byte {offset - 4} does not fit in {len(data)} bytes")
    return data[offset : offset + length - 1].decode("utf-8"), offset + length


def _decode_from(cls: type, data: bytes, offset: int):
    values = {}
    for name, kind, detail in _plan_of(cls):
        if kind == "scalar":
            packer, size = detail
            offset = _align(offset, size)
            (values[name],) = packer.unpack_from(data, offset)
            offset += size
        elif kind == "float64[]":
            offset = _align(offset, 4)
            (count,) = _U32.unpack_from(data, offset)
            offset += 4
            if count:
                offset = _align(offset, 8)
                if offset + 8 * count > len(data):
                    raise DecodeError(
                        f"{cls.__name__}.{name}: {count} float64 do not fit in {len(data)} bytes"
                    )
                values[name] = np.frombuffer(data, "<f8", count, offset).tolist()
                offset += 8 * count
            else:
                values[name] = []
        elif kind == "string":
            values[name], offset = _read_string(data, offset)
        elif kind == "string[]":
            offset = _align(offset, 4)
            (count,) = _U32.unpack_from(data, offset)
            offset += 4
            if count > len(data):
                raise DecodeError(f"{cls.__name__}.{name}: {count} strings do not fit in {len(data)} bytes")
            texts = []
            for _ in range(count):
                text, offset = _read_string(data, offset)
                texts.append(text)
            values[name] = texts
        else:
            values[name], offset = _decode_from(detail, data, offset)
    return cls(**values), offset


def decode_sample(cls: type, data: bytes):
    """A received sample: little-endian XCDR1 (what every peer here sends) with this codec, any
    other representation (big endian, XCDR2) with cyclonedds' generic deserializer."""
    if data[:4] == ENCAPSULATION_CDR_LE:
        return decode(cls, data)
    return cls.deserialize(data)


def decode(cls: type, data: bytes):
    """Parses one serialized message (with header); raises DecodeError on malformed input."""
    if data[:4] != ENCAPSULATION_CDR_LE:
        raise DecodeError(f"{cls.__name__}: encapsulation {bytes(data[:4]).hex()} is not CDR little endian")
    try:
        message, _ = _decode_from(cls, data, 4)
    except (struct.error, UnicodeDecodeError) as error:
        raise DecodeError(f"{cls.__name__}: {error}") from error
    return message
