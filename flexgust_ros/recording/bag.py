"""rosbag2 bags in MCAP: the file side of the simulator node's recording (no ROS import).

A bag is what ``ros2 bag record -s mcap`` of ROS 2 Jazzy writes: a directory ``<name>/`` with one
MCAP file ``<name>_0.mcap`` and ``metadata.yaml``.  The MCAP container is written by the ``mcap``
library (``mcap.writer.Writer``), with the conventions of its ``ros2`` profile
(https://mcap.dev/spec/registry#ros2): profile ``ros2``, one schema per message type named
``package/msg/Type`` in encoding ``ros2msg`` (the type's ``.msg`` text followed by that of every
type it uses, each after a line of 80 ``=`` and ``MSG: package/Type``), one channel per topic with
message encoding ``cdr`` and the metadata ``offered_qos_profiles`` (YAML) and ``topic_type_hash``.
The message bytes are the caller's (the node passes what rclpy serialises: the CDR it publishes);
this module encodes no message.

``metadata.yaml`` (``rosbag2_bagfile_information``, version 9 as rosbag2 of Jazzy writes it: the
topics with their types, QoS, type hashes and message counts, the file, the start time and
duration) is written when the bag is closed, atomically; it is what ``ros2 bag info`` and
``ros2 bag play`` read first.  MCAP's summary (statistics, chunk and message indexes) is written by
``finish``.  Memory is bounded: messages are written in compressed chunks of
:data:`CHUNK_SIZE_BYTES`, and the writer keeps only one index entry per chunk.  A bag that was not
closed (SIGKILL, power loss) has no summary and no ``metadata.yaml``: MCAP readers read it up to its
last complete chunk, and ``ros2 bag reindex`` writes its ``metadata.yaml``.

The message definitions come from the ``.msg`` files installed with the message packages
(``share/<package>/msg/<Type>.msg`` under ``AMENT_PREFIX_PATH`` on a ROS install, under the Python
prefix for the PyPI wheels), as rosbag2 reads them, and the type hashes from the ``.json`` type
descriptions beside them.
"""

from __future__ import annotations

import dataclasses
import os
import re
import shutil
import sys
from pathlib import Path

import yaml

from ..errors import InputError

#: rosbag2's metadata version of ROS 2 Jazzy
ROSBAG2_VERSION = 9
#: [B] uncompressed size at which a chunk is compressed and written (mcap's default): the memory a
#: bag holds, and what an unclosed file loses at most
CHUNK_SIZE_BYTES = 1024 * 1024
#: the separator between the definitions of a ros2msg schema
MSG_SEPARATOR = '=' * 80
#: rosbag2's serialisation of an infinite QoS duration (RMW_DURATION_INFINITE)
INFINITE_DURATION = {'sec': 9223372036, 'nsec': 854775807}
PRIMITIVE_TYPES = frozenset(('bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
                             'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'))
_FIELD_TYPE = re.compile(r'^([A-Za-z0-9_/]+)')


@dataclasses.dataclass(frozen=True)
class BagTopic:
    """A topic of a bag.

    Attributes
    ----------
    name : str
        Fully qualified (``/odom``), as ``ros2 bag`` lists it.
    type_name : str
        ``package/msg/Type``.
    reliability, durability : str
        ``reliable``/``best_effort``, ``volatile``/``transient_local``: the QoS it is offered with
        (what ``ros2 bag play`` offers it with again).
    depth : int
        Keep-last history depth.
    """

    name: str
    type_name: str
    reliability: str = 'reliable'
    durability: str = 'volatile'
    depth: int = 10

    def qos_profiles(self):
        """``offered_qos_profiles`` as rosbag2 (metadata version 9) writes them."""
        return [{'history': 'keep_last', 'depth': int(self.depth), 'reliability': self.reliability,
                 'durability': self.durability, 'deadline': dict(INFINITE_DURATION),
                 'lifespan': dict(INFINITE_DURATION), 'liveliness': 'automatic',
                 'liveliness_lease_duration': dict(INFINITE_DURATION), 'avoid_ros_namespace_conventions': False}]


# ---------------------------------------------------------------------------------------------
# Message definitions
# ---------------------------------------------------------------------------------------------

def interface_prefixes():
    """The install prefixes searched for ``share/<package>/msg``: ``AMENT_PREFIX_PATH``, then the
    Python prefix (where the PyPI wheels of ROS 2 put them)."""
    out = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    out += [sys.prefix]
    return [Path(p) for p in out]


def interface_file(type_name, suffix='.msg', prefixes=None):
    """The installed file ``share/<package>/msg/<Type><suffix>`` of ``package/msg/Type``; InputError
    when no prefix has it."""
    package, kind, name = _split_type(type_name)
    searched = interface_prefixes() if prefixes is None else [Path(p) for p in prefixes]
    for prefix in searched:
        path = prefix / 'share' / package / kind / f'{name}{suffix}'
        if path.is_file():
            return path
    raise InputError(f'no {package}/{kind}/{name}{suffix} under {", ".join(str(p / "share") for p in searched)}: '
                     f'is the message package {package} installed?')


def _split_type(type_name):
    parts = type_name.split('/')
    if len(parts) == 2:
        parts = [parts[0], 'msg', parts[1]]
    if len(parts) != 3 or not all(parts):
        raise InputError(f'message type {type_name!r}: expected package/msg/Type')
    return parts


def _dependencies(text, package):
    """The message types (``package/msg/Type``) used by the fields of a ``.msg`` text."""
    out = []
    for line in text.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        m = _FIELD_TYPE.match(line)
        base = m.group(1) if m else ''
        if not base or base in PRIMITIVE_TYPES:
            continue  # a primitive field or constant (bounded strings and arrays keep their base type)
        parts = base.split('/')
        full = f'{parts[0]}/msg/{parts[-1]}' if len(parts) > 1 else f'{package}/msg/{base}'
        if full not in out:
            out.append(full)
    return out


def message_definition(type_name, prefixes=None):
    """The ros2msg schema text of ``package/msg/Type``: its ``.msg`` file, then every type it uses
    (depth first, each once) after :data:`MSG_SEPARATOR` and ``MSG: package/Type``."""
    package, _, _ = _split_type(type_name)
    text = interface_file(type_name, prefixes=prefixes).read_text()
    parts = [text.rstrip('\n')]
    seen = {type_name}
    stack = list(reversed(_dependencies(text, package)))
    while stack:
        dep = stack.pop()
        if dep in seen:
            continue
        seen.add(dep)
        dep_package, _, dep_name = _split_type(dep)
        dep_text = interface_file(dep, prefixes=prefixes).read_text()
        parts.append(f'{MSG_SEPARATOR}\nMSG: {dep_package}/{dep_name}\n{dep_text.rstrip(chr(10))}')
        stack.extend(reversed([d for d in _dependencies(dep_text, dep_package) if d not in seen]))
    return '\n'.join(parts) + '\n'


class CdrLength:
    """The exact length of CDR messages of one type (encapsulation header included), found by
    decoding them with ``mcap_ros2``'s dynamic decoder from the type's schema.

    Why: ``rclpy.serialization.serialize_message`` with rmw_fastrtps of Jazzy (8.4) returns a buffer
    of the *estimated* serialized size, so a message may end in up to a few dozen bytes that are not
    part of it (seen: 8 bytes of stale memory after a JointState).  A subscriber ignores them, but
    the bytes of a bag must be the message: rosbags refuses such a record ("CDR message size
    mismatch").  The node publishes and records the bytes cut to this length.
    """

    def __init__(self, type_name, definition):
        from mcap_ros2._cdr import CdrReader
        from mcap_ros2._dynamic import TimeDefinition, _for_each_msgdef, _read_complex_type

        package, _, name = _split_type(type_name)
        msgdefs = {'builtin_interfaces/Time': TimeDefinition, 'builtin_interfaces/Duration': TimeDefinition}

        def add(schema_name, short_name, msgdef):
            msgdefs[schema_name] = msgdefs[short_name] = msgdef

        _for_each_msgdef(f'{package}/{name}', definition, add)
        self._msgdef, self._msgdefs = msgdefs[f'{package}/{name}'], msgdefs
        self._reader, self._read = CdrReader, _read_complex_type
        self._cache = {}

    def __call__(self, data):
        """[B] the length of the message at the start of ``data``."""
        reader = self._reader(data)
        self._read(self._msgdef, self._msgdefs, reader, self._cache)
        return reader.decoded_bytes()


def type_hash(type_name, prefixes=None):
    """The type description hash (``RIHS01_...``) of ``package/msg/Type`` from its installed ``.json``
    type description; '' when there is none (ROS distributions before Jazzy)."""
    import json

    try:
        path = interface_file(type_name, '.json', prefixes)
    except InputError:
        return ''
    for entry in json.loads(path.read_text()).get('type_hashes', []):
        if entry.get('type_name') == type_name:
            return entry.get('hash_string', '')
    return ''


# ---------------------------------------------------------------------------------------------
# The bag
# ---------------------------------------------------------------------------------------------

def check_bag_path(path):
    """``path`` as a new bag directory: its parent an existing, writable directory and ``path``
    itself not there yet (as ``ros2 bag record -o``, which refuses an existing bag).  InputError
    names what is wrong; nothing is created."""
    text = str(path).strip() if path is not None else ''
    if not text:
        raise InputError('bag.path is empty')
    p = Path(text).expanduser().absolute()
    if p.exists():
        raise InputError(f'bag.path {p} already exists: a bag is written into a new directory')
    parent = p.parent
    if not parent.is_dir():
        why = 'is not a directory' if parent.exists() else 'does not exist'
        raise InputError(f'bag.path {p}: its parent {parent} {why}')
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f'bag.path {p}: its parent {parent} is not writable')
    return p


class BagWriter:
    """A rosbag2 bag (MCAP storage) being written (module docstring).

    Parameters
    ----------
    path : str or Path
        The bag directory to create (:func:`check_bag_path`).
    topics : sequence of BagTopic
        Every topic the bag may hold; their schemas and channels are written at once.
    chunk_size : int
        [B] see :data:`CHUNK_SIZE_BYTES`.
    prefixes : sequence of path, optional
        Where the message definitions are found (:func:`interface_prefixes`).

    Raises InputError (bad path, unknown message type) or OSError; then nothing is left behind.
    """

    def __init__(self, path, topics, *, chunk_size=CHUNK_SIZE_BYTES, prefixes=None):
        from mcap.writer import CompressionType, Writer

        self.path = check_bag_path(path)
        self.topics = tuple(topics)
        names = [t.name for t in self.topics]
        if len(set(names)) != len(names):
            raise InputError(f'bag topics repeated: {names}')
        schemas = {t.type_name: (message_definition(t.type_name, prefixes), type_hash(t.type_name, prefixes))
                   for t in self.topics}  # before anything is created: an unknown type leaves nothing behind
        #: the ros2msg schema text of every type in the bag
        self.definitions = {ty: text for ty, (text, _) in schemas.items()}
        self.file = self.path / f'{self.path.name}_0.mcap'
        self.counts = {n: 0 for n in names}
        self.start_ns = self.end_ns = None
        self._closed = False
        self.path.mkdir()
        try:
            self._stream = open(self.file, 'xb')
            self._writer = Writer(self._stream, chunk_size=int(chunk_size), compression=CompressionType.ZSTD)
            self._writer.start(profile='ros2', library='flexgust_ros (mcap)')
            schema_ids = {ty: self._writer.register_schema(ty, 'ros2msg', text.encode())
                          for ty, (text, _) in schemas.items()}
            self._hash = {t.name: schemas[t.type_name][1] for t in self.topics}
            self._channel = {}
            for t in self.topics:
                meta = {'offered_qos_profiles': yaml.safe_dump(t.qos_profiles(), sort_keys=False),
                        'topic_type_hash': self._hash[t.name]}
                self._channel[t.name] = self._writer.register_channel(t.name, 'cdr', schema_ids[t.type_name], meta)
            self._stream.flush()
        except BaseException:
            self.abort()
            raise

    @property
    def message_count(self):
        return sum(self.counts.values())

    def write(self, topic, log_time_ns, publish_time_ns, data):
        """One message of ``topic`` (its name) with the CDR bytes ``data``: ``log_time_ns`` orders
        the bag (``ros2 bag play`` replays by it), ``publish_time_ns`` is kept beside it."""
        self._writer.add_message(self._channel[topic], log_time=int(log_time_ns), data=bytes(data),
                                 publish_time=int(publish_time_ns), sequence=self.counts[topic])
        self.counts[topic] += 1
        if self.start_ns is None:
            self.start_ns = int(log_time_ns)
        self.end_ns = int(log_time_ns)

    def metadata(self):
        """``metadata.yaml`` as a dict (``rosbag2_bagfile_information``)."""
        start = self.start_ns or 0
        duration = 0 if self.end_ns is None else self.end_ns - start
        count = self.message_count
        return {'rosbag2_bagfile_information': {
            'version': ROSBAG2_VERSION,
            'storage_identifier': 'mcap',
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': count,
            'topics_with_message_count': [
                {'topic_metadata': {'name': t.name, 'type': t.type_name, 'serialization_format': 'cdr',
                                    'offered_qos_profiles': t.qos_profiles(),
                                    'type_description_hash': self._hash[t.name]},
                 'message_count': self.counts[t.name]}
                for t in self.topics],
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [self.file.name],
            'files': [{'path': self.file.name, 'starting_time': {'nanoseconds_since_epoch': start},
                       'duration': {'nanoseconds': duration}, 'message_count': count}],
            'custom_data': None,
            'ros_distro': 'jazzy',
        }}

    def close(self):
        """Finish the MCAP file (summary, footer) and write ``metadata.yaml``; idempotent."""
        if self._closed:
            return
        self._closed = True
        meta = self.metadata()
        # rosbag2 keeps the same document in the file, as MCAP metadata 'rosbag2'
        self._writer.add_metadata('rosbag2', {'serialized_metadata': yaml.safe_dump(
            meta['rosbag2_bagfile_information'], sort_keys=False)})
        self._writer.finish()
        self._stream.close()
        tmp = self.path / 'metadata.yaml.tmp'
        tmp.write_text(yaml.safe_dump(meta, sort_keys=False))
        tmp.replace(self.path / 'metadata.yaml')

    def abort(self):
        """Remove the bag (a start-up that failed after it was created): nothing half-written."""
        self._closed = True
        stream = getattr(self, '_stream', None)
        if stream is not None:
            stream.close()
        shutil.rmtree(self.path, ignore_errors=True)
