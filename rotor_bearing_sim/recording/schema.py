"""
Message definitions (ros2msg schema text) as rosbag2 writes them into MCAP files.

rosbag2 (``rosbag2_cpp`` LocalMessageDefinitionSource, used by ``rosbag2_storage_mcap``) builds a
schema as the type's ``.msg`` file read verbatim (comments kept), then, depth first and for every
nested type not yet written, a newline, a line of 80 ``=``, ``MSG: <type as named in the field>``
and that type's ``.msg`` text. Dependencies of one file are visited in sorted order (a
``std::set``) and named as they appear in the field, prefixed with the package for local names
(``PointField`` in sensor_msgs becomes ``sensor_msgs/PointField``). This module reproduces that
byte for byte.
"""

import functools
import importlib
import json
import os
import re
import sys
from typing import List, Optional, Set, Tuple

# The field-type pattern rosbag2 uses on .msg text ("foo_msgs/Bar" in "foo_msgs/Bar[] bar").
_MSG_FIELD_TYPE_RE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_PRIMITIVE_TYPES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string'})
_ROS_NAME = r'[a-zA-Z][a-zA-Z0-9_]*'
_TYPE_RE = re.compile(r'^(%s)/(?:(%s)/)?(%s)$' % (_ROS_NAME, _ROS_NAME, _ROS_NAME))
DELIMITER = '=' * 80 + '\n'
MAX_RECURSION_DEPTH = 50  # as rosbag2 (ROSBAG2_CPP_LOCAL_MESSAGE_DEFINITION_SOURCE_MAX_...)


class SchemaError(LookupError):
    """A message type name is malformed or its definition file cannot be found."""


def split_type_name(type_name: str) -> Tuple[str, str, str]:
    """Split 'pkg/msg/Type' or 'pkg/Type' into (package, interface kind, type)."""
    match = _TYPE_RE.match(type_name)
    if match is None:
        raise SchemaError(
            "message type name '%s' is not of the form 'pkg/msg/Type'" % type_name)
    package, kind, name = match.groups()
    return package, kind or 'msg', name


def type_name_of(msg_class) -> str:
    """Return the ROS type name 'pkg/msg/Type' of a generated message class or instance."""
    cls = msg_class if isinstance(msg_class, type) else type(msg_class)
    module_parts = cls.__module__.split('.')
    if len(module_parts) < 2:
        raise SchemaError('%r is not a generated ROS message class' % (cls,))
    return '%s/%s/%s' % (module_parts[0], module_parts[1], cls.__name__)


def _share_directories(package: str) -> List[str]:
    """Return the candidate share directories of a package, the ament index first."""
    candidates = []
    if os.environ.get('AMENT_PREFIX_PATH'):
        try:
            from ament_index_python.packages import get_package_share_directory
            candidates.append(get_package_share_directory(package))
        except (ImportError, LookupError, ValueError):
            pass
    candidates.append(os.path.join(sys.prefix, 'share', package))
    return candidates


def find_interface_file(type_name: str, extension: str = '.msg') -> str:
    """Return the path of the installed interface file ('.msg', '.json') of a type."""
    package, kind, name = split_type_name(type_name)
    for share in _share_directories(package):
        path = os.path.join(share, kind, name + extension)
        if os.path.isfile(path):
            return path
    raise SchemaError("no %s definition found for '%s' (looked in %s)" % (
        extension, type_name, ', '.join(_share_directories(package))))


@functools.lru_cache(maxsize=None)
def _load_msg_text(type_name: str) -> str:
    """Read the .msg file of a type, byte for byte."""
    with open(find_interface_file(type_name), 'rb') as stream:
        return stream.read().decode('utf-8')


def _dependencies(text: str, package: str) -> List[str]:
    """Return the sorted nested type names a .msg text refers to, as rosbag2 names them."""
    found: Set[str] = set()
    for match in _MSG_FIELD_TYPE_RE.finditer(text):
        field_type = match.group(1)
        if field_type in _PRIMITIVE_TYPES:
            continue
        found.add(field_type if '/' in field_type else package + '/' + field_type)
    # std::set<std::string> orders by bytes, as sorted() does for ASCII names.
    return sorted(found)


@functools.lru_cache(maxsize=None)
def message_definition(type_name: str) -> str:
    """
    Return the ros2msg schema text of a type, as rosbag2 writes it.

    ``type_name`` is 'pkg/msg/Type'. Raises SchemaError when a definition is missing.
    """
    seen: Set[str] = set()

    def append_recursive(name: str, depth: int) -> str:
        if depth <= 0:
            raise SchemaError('reached max recursion depth resolving ' + type_name)
        text = _load_msg_text(name)
        result = text
        for dependency in _dependencies(text, split_type_name(name)[0]):
            if dependency not in seen:
                seen.add(dependency)
                result += '\n' + DELIMITER + 'MSG: ' + dependency + '\n'
                result += append_recursive(dependency, depth - 1)
        return result

    return append_recursive(type_name, MAX_RECURSION_DEPTH)


@functools.lru_cache(maxsize=None)
def type_description_hash(type_name: str) -> Optional[str]:
    """Return the REP-2011 type hash ('RIHS01_...') from the installed .json, or None."""
    try:
        with open(find_interface_file(type_name, '.json'), 'r', encoding='utf-8') as stream:
            description = json.load(stream)
    except (SchemaError, OSError, ValueError):
        return None
    for entry in description.get('type_hashes', []):
        if entry.get('type_name') == type_name:
            return entry.get('hash_string')
    return None


def message_class(type_name: str):
    """Import the message class of 'pkg/msg/Type' (or 'pkg/Type'); ImportError if missing."""
    package, kind, name = split_type_name(type_name) if _TYPE_RE.match(type_name) else (
        None, None, None)
    if package is None:
        raise ImportError("'%s' is not a ROS message type name" % type_name)
    module = importlib.import_module('%s.%s' % (package, kind))
    return getattr(module, name)
