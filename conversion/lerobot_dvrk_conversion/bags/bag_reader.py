"""Open a ROS 1 or ROS 2 bag with rosbags (no ROS needed) and give the message types read a definition.

ROS 1 bags and mcap files embed the definition of every type they hold, and so do sqlite3 (.db3) bags
of schema 4 and later; older .db3 bags embed none. A type the bag does not define is taken from a
standard type store (`TypeSettings.store`, ROS 2 Humble by default: the standard messages have not
changed between distributions) and from the user's own `.msg` files (`TypeSettings.msg_dirs`); a type
found in neither cannot be read, and the bag is reported with its topic and type.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from rosbags.interfaces import MessageDefinitionFormat
from rosbags.rosbag1 import Reader as Ros1Reader
from rosbags.rosbag2 import Reader as Ros2Reader
from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore
from rosbags.typesys.base import Nodetype
from rosbags.typesys.store import Typestore

from lerobot_dvrk_conversion.bags.errors import BagError, describe_error

DEFAULT_STORE = "ros2_humble"


class TypeDefinitionError(ValueError):
    """A `--typestore` or `--msg-dir` that cannot be used (an unknown store, an unreadable .msg)."""


@dataclass(frozen=True)
class TypeSettings:
    """Where definitions come from for the types a bag does not define itself."""

    store: str = DEFAULT_STORE
    msg_dirs: tuple[Path, ...] = ()
    """Folders searched for `<package>/msg/<Type>.msg` files (a ROS package layout)."""

    def to_json(self) -> dict:
        return {"store": self.store, "msg_types": sorted(user_types(self))}


@functools.cache
def user_types(types: TypeSettings) -> dict:
    """The definitions of the .msg files under `types.msg_dirs`, by type name."""
    found: dict = {}
    for folder in types.msg_dirs:
        for path in sorted(Path(folder).rglob("*.msg")):
            if path.parent.name != "msg":
                continue
            name = f"{path.parent.parent.name}/msg/{path.stem}"
            try:
                found.update(get_types_from_msg(path.read_text(), name))
            except Exception as err:  # rosbags' parser raises its own and plain errors alike
                raise TypeDefinitionError(f"{path}: not a readable .msg definition ({err})") from err
    return found


@functools.cache
def fallback_store(types: TypeSettings) -> Typestore:
    """The standard store named by `types.store` with the types of the user's .msg files added."""
    try:
        store = get_typestore(Stores(types.store))
    except ValueError as err:
        choices = ", ".join(s.value for s in Stores if s is not Stores.EMPTY)
        raise TypeDefinitionError(f"unknown type store {types.store!r}: use one of {choices}") from err
    extra = {name: defs for name, defs in user_types(types).items() if name not in store.fielddefs}
    if extra:
        store.register(extra)
    return store


class Bag:
    """An open bag (ROS 1 file, ROS 2 folder or bare .db3/.mcap file) whose type store defines the types
    of the topics asked for, and nothing else: parsing every definition a bag holds, or loading a whole
    standard store, would cost each of the converter's workers more than its share of the bag."""

    def __init__(self, path: Path, reader, typestore: Typestore):
        self.path = path
        self.ros1 = isinstance(reader, Ros1Reader)
        self._reader = reader
        self.typestore = typestore

    @property
    def connections(self) -> list:
        return list(self._reader.connections)

    def messages(self, connections: list):
        """(connection, receive time ns, raw bytes) of `connections`, in the bag's order."""
        return self._reader.messages(connections)

    def deserialize(self, raw: bytes, msgtype: str):
        if self.ros1:
            return self.typestore.deserialize_ros1(raw, msgtype)
        return self.typestore.deserialize_cdr(raw, msgtype)


@contextmanager
def open_bag(path: Path, types: TypeSettings, topics: list[str] = ()) -> Iterator[Bag]:
    """`path` open, its type store defining the types of `topics` (those the bag has), or a BagError
    naming the bag (unreadable) or the topic (a type without a definition)."""
    try:
        reader = _storage_reader(path)
        reader.open()
    except Exception as err:  # rosbags raises many types for damaged files (struct, sqlite, yaml, ...)
        raise BagError(path, None, f"cannot be read ({describe_error(err, path)})") from err
    try:
        yield Bag(path, reader, _typestore(path, reader, types, topics))
    finally:
        reader.close()


def _storage_reader(path: Path):
    """rosbags' reader of `path`. A ROS 2 folder of one storage file whose messages are not compressed
    one by one is read through that file: the same messages in the same order, without parsing its
    metadata.yaml (a file compressed whole has another suffix, so it is read through the folder)."""
    if path.suffix == ".bag":
        return Ros1Reader(path)
    if path.is_dir():
        storage = [p for p in path.iterdir() if p.suffix in (".db3", ".mcap")]
        metadata = (path / "metadata.yaml").read_text()
        if len(storage) == 1 and not re.search(r"compression_mode:\s*['\"]?message", metadata, re.IGNORECASE):
            return Ros2Reader(storage[0])
    return Ros2Reader(path)


def _typestore(path: Path, reader, types: TypeSettings, topics: list[str]) -> Typestore:
    """A store with the definitions of the wanted topics' types: the bag's own, else the fallback's."""
    store = get_typestore(Stores.EMPTY)
    found: dict = {}
    missing: dict[str, str] = {}
    for connection in reader.connections:
        if connection.topic not in topics or connection.msgtype in found:
            continue
        definition = connection.msgdef
        try:
            if definition.format == MessageDefinitionFormat.MSG:
                found.update(get_types_from_msg(definition.data, connection.msgtype))
            elif definition.format == MessageDefinitionFormat.IDL:
                found.update(_idl_types(definition.data))
            else:
                missing[connection.msgtype] = connection.topic
        except Exception as err:  # a definition rosbags' parser refuses
            raise BagError(
                path, connection.topic, f"the definition of {connection.msgtype} cannot be parsed ({err})"
            ) from err
    if missing:
        fallback = fallback_store(types)
        for msgtype, topic in missing.items():
            if msgtype not in fallback.fielddefs:
                raise BagError(
                    path,
                    topic,
                    f"type {msgtype} has no definition in the bag (ROS 2 .db3 bags before schema 4 carry "
                    "none) and is not a standard type: give its .msg file with --msg-dir",
                )
            found.update(_closure(fallback.fielddefs, msgtype))
    store.register(found)
    return store


def _idl_types(data: str) -> dict:
    """The types of an IDL definition, or of several concatenated as rosbag2 stores them."""
    separator = "=" * 80 + "\n"
    if not data.startswith(f"{separator}IDL: "):
        return get_types_from_idl(data)
    found: dict = {}
    for block in data.split(separator)[1:]:
        found.update(get_types_from_idl(block.split("\n", 1)[1]))
    return found


def _closure(fielddefs: dict, msgtype: str) -> dict:
    """`msgtype` and every type its fields use, as `fielddefs` defines them."""
    found: dict = {}
    todo = [msgtype]
    while todo:
        name = todo.pop()
        if name in found:
            continue
        found[name] = fielddefs[name]
        for _, desc in fielddefs[name][1]:
            inner = desc[1][0] if desc[0] in (Nodetype.ARRAY, Nodetype.SEQUENCE) else desc
            if inner[0] == Nodetype.NAME:
                todo.append(inner[1])
    return found


def connections_of(bag: Bag, topic: str) -> list:
    return [c for c in bag.connections if c.topic == topic]


def bag_topics(bag: Bag) -> dict[str, str]:
    """Topic -> message type (the first connection's, for a topic recorded from several)."""
    topics: dict[str, str] = {}
    for connection in bag.connections:
        topics.setdefault(connection.topic, connection.msgtype)
    return topics
