"""ros2msg message definitions and type hashes, as rosbag2 (Jazzy) stores them in a bag.

``message_definition_text`` gives the schema text of a type from the installed ``.msg``
files; ``type_description_hash`` its RIHS01 hash from the generated ``.json``. No rclpy.
"""

from __future__ import annotations

import json
import re
import sys
from collections.abc import Iterator
from pathlib import Path

from formation_guidance.errors import BagError

# What local_message_definition_source.cpp uses to find field types in a .msg text and which
# of them it never expands. Kept identical (incl. its omissions, e.g. wstring) on purpose.
_MSG_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_PRIMITIVE_TYPES = frozenset(
    {
        "bool",
        "byte",
        "char",
        "float32",
        "float64",
        "int8",
        "uint8",
        "int16",
        "uint16",
        "int32",
        "uint32",
        "int64",
        "uint64",
        "string",
    }
)
_ROS_NAME = r"[a-zA-Z][a-zA-Z0-9_]*"
_TYPE_NAME = re.compile(rf"^({_ROS_NAME})/(?:({_ROS_NAME})/)?({_ROS_NAME})$")
_MAX_RECURSION_DEPTH = 50  # ROSBAG2_CPP_LOCAL_MESSAGE_DEFINITION_SOURCE_MAX_RECURSION_DEPTH
_DELIMITER = "=" * 80 + "\n"


def split_type_name(type_name: str) -> tuple[str, str, str]:
    """``pkg/Type`` or ``pkg/msg/Type`` -> (pkg, namespace, Type)."""
    match = _TYPE_NAME.match(type_name)
    if match is None:
        raise BagError(f"invalid message type name {type_name!r} (want pkg/msg/Type)")
    pkg, namespace, name = match.groups()
    return pkg, namespace or "msg", name


def _share_dirs(pkg: str) -> Iterator[Path]:
    """Candidate share directories of ``pkg``: the ament index first, then the venv's share."""
    try:
        from ament_index_python.packages import get_package_share_directory

        yield Path(get_package_share_directory(pkg))
    except (ImportError, LookupError, OSError, ValueError):
        # Without a sourced workspace (AMENT_PREFIX_PATH unset) the index is unavailable;
        # the PyPI ROS wheels still install share/<pkg> under the interpreter prefix.
        pass
    for prefix in dict.fromkeys((sys.prefix, sys.base_prefix)):
        yield Path(prefix) / "share" / pkg


def interface_file(type_name: str, suffix: str = ".msg") -> Path:
    """Path of the ``.msg`` (or ``.json``, ``.idl``) file of ``pkg/msg/Type``."""
    pkg, namespace, name = split_type_name(type_name)
    for share in _share_dirs(pkg):
        candidate = share / namespace / f"{name}{suffix}"
        if candidate.is_file():
            return candidate
    raise BagError(f"no {suffix} file for message type {type_name!r}")


def _read_text(path: Path) -> str:
    # newline="" keeps the bytes as rosbag2's std::ifstream reads them (no newline translation).
    with path.open(encoding="utf-8", newline="") as f:
        return f.read()


def _msg_dependencies(text: str, package: str) -> list[str]:
    """Nested type names of a .msg text, sorted and spelled like rosbag2 does (std::set)."""
    deps = set()
    for match in _MSG_FIELD_TYPE.finditer(text):
        name = match.group(1)
        if name in _PRIMITIVE_TYPES:
            continue
        deps.add(name if "/" in name else f"{package}/{name}")
    return sorted(deps)


def message_definition_text(type_name: str) -> str:
    """The full ros2msg schema text of ``pkg/msg/Type`` exactly as rosbag2 (Jazzy) stores it.

    Mirrors ``LocalMessageDefinitionSource::get_full_text``: the root ``.msg`` text unchanged,
    then for each nested type not yet written (depth first, each level's dependencies in
    sorted order) ``"\\n" + "=" * 80 + "\\nMSG: <name>\\n" + <its .msg text>``, where
    ``<name>`` is spelled as in the parent file (``geometry_msgs/Vector3``).
    """
    cache: dict[str, tuple[str, list[str]]] = {}
    # Like rosbag2, the root itself is not marked as seen; only dependencies are.
    seen: set[str] = set()

    def load(name: str) -> tuple[str, list[str]]:
        if name not in cache:
            pkg, _, _ = split_type_name(name)
            text = _read_text(interface_file(name))
            cache[name] = (text, _msg_dependencies(text, pkg))
        return cache[name]

    def append_recursive(name: str, depth: int) -> str:
        if depth <= 0:
            raise BagError(f"reached max recursion depth resolving definition of {type_name}")
        text, deps = load(name)
        parts = [text]
        for dep in deps:
            if dep not in seen:
                seen.add(dep)
                parts += ["\n", _DELIMITER, f"MSG: {dep}\n", append_recursive(dep, depth - 1)]
        return "".join(parts)

    return append_recursive(type_name, _MAX_RECURSION_DEPTH)


def type_description_hash(type_name: str) -> str:
    """RIHS01 type hash of ``pkg/msg/Type`` from the generated ``.json``; "" if unavailable.

    Same value as rclpy's ``TopicEndpointInfo.topic_type_hash`` and rosbag2's
    ``type_description_hash``, without importing rclpy.
    """
    try:
        doc = json.loads(_read_text(interface_file(type_name, ".json")))
    except (BagError, OSError, ValueError):
        return ""
    full = "/".join(split_type_name(type_name))
    for entry in doc.get("type_hashes", []):
        if entry.get("type_name") == full:
            return str(entry.get("hash_string", ""))
    return ""
