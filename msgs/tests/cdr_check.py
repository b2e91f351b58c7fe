"""Cross-check of the Rust crate's CDR encoding with rclpy's (run by tests/cdr.rs).

usage: python cdr_check.py DIR

DIR/manifest.json lists {"type": "pkg/msg/Name", "file": "K"}; for each entry DIR/K.json
holds the message's values (serde's JSON of the Rust struct) and DIR/K.rust.cdr the
Rust crate's serialized bytes. This script writes
  DIR/K.from_rust.json  rclpy's deserialize_message of K.rust.cdr, as JSON
  DIR/K.py.cdr          rclpy's serialize_message of a message filled from K.json
and the Rust test compares both with its own. Serialization functions only: this never
calls rclpy.init() and never creates a node, so no DDS participant and no network traffic.
"""

import array
import importlib
import json
import sys
from pathlib import Path

import numpy
from rclpy.serialization import deserialize_message, serialize_message
from rosidl_parser.definition import AbstractNestedType, BasicType, NamespacedType


def message_class(type_name):
    pkg, sub, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{sub}"), name)


def namespaced_class(t):
    return getattr(importlib.import_module(".".join(t.namespaces)), t.name)


def to_plain(value):
    """A message as nested dicts and lists of plain Python values."""
    if hasattr(value, "get_fields_and_field_types"):
        # A `byte` field (IDL octet) is a one-byte bytes object in rclpy, a u8 in Rust.
        return {
            f: getattr(value, f)[0] if t == "octet" else to_plain(getattr(value, f))
            for f, t in value.get_fields_and_field_types().items()
        }
    if isinstance(value, (list, tuple, array.array, numpy.ndarray, bytes)):
        return [to_plain(v) for v in value]
    if isinstance(value, numpy.generic):
        return value.item()
    return value


def from_plain(cls, values):
    """A message of class `cls` filled from nested dicts (every field must be given)."""
    msg = cls()
    fields = list(cls.get_fields_and_field_types())
    if sorted(fields) != sorted(values):
        raise ValueError(f"{cls.__name__}: fields {fields}, JSON has {list(values)}")
    for name, slot in zip(fields, cls.SLOT_TYPES):
        v = values[name]
        if isinstance(slot, NamespacedType):
            v = from_plain(namespaced_class(slot), v)
        elif isinstance(slot, AbstractNestedType) and isinstance(slot.value_type, NamespacedType):
            v = [from_plain(namespaced_class(slot.value_type), x) for x in v]
        elif isinstance(slot, BasicType) and slot.typename == "octet":
            v = bytes([v])
        setattr(msg, name, v)
    return msg


def main():
    d = Path(sys.argv[1])
    manifest = json.loads((d / "manifest.json").read_text())
    for entry in manifest:
        cls = message_class(entry["type"])
        k = entry["file"]
        rust_bytes = (d / f"{k}.rust.cdr").read_bytes()
        decoded = deserialize_message(rust_bytes, cls)
        (d / f"{k}.from_rust.json").write_text(json.dumps(to_plain(decoded)))
        values = json.loads((d / f"{k}.json").read_text())
        (d / f"{k}.py.cdr").write_bytes(serialize_message(from_plain(cls, values)))
        print(f"{entry['type']}: {len(rust_bytes)} bytes")


if __name__ == "__main__":
    main()
