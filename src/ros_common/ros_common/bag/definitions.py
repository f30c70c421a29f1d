"""Message types a bag may hold: the allow-list, type names and rosbag2 ``ros2msg`` definitions.

A type name comes from the network and from files: only ``pkg/msg/Type`` of the packages the
pipeline uses (:data:`ALLOWED_PACKAGES`) passes, and it does so before any file is looked for.
"""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path
from typing import Any, cast

from ros_common.bag.errors import BagError, TypeRefused

#: The message packages the pipeline uses: the only ones whose types a recording may name, and
#: whose Python modules the recorder and replay import (type names come from the network and
#: from files). Every other type is refused, never imported.
ALLOWED_PACKAGES = frozenset({'std_msgs', 'nav_msgs', 'geometry_msgs', 'diagnostic_msgs',
                              'builtin_interfaces', 'rcl_interfaces'})
#: Deepest nesting of message types a definition may have (rosbag2 stops at 50).
MAX_DEFINITION_DEPTH = 50

_TYPE_NAME = re.compile(r'([a-z][a-z0-9_]*)/msg/([A-Z][A-Za-z0-9]*)')


def check_type_name(type_name: str) -> tuple[str, str]:
    """``(package, Type)`` of ``pkg/msg/Type`` if the package is one the pipeline uses.

    Raises
    ------
    TypeRefused
        for anything else (``os/msg/system``, ``../x``), with the reason.
    """
    text = type_name if isinstance(type_name, str) else ''
    pkg = text.partition('/')[0]
    if re.fullmatch(r'[a-z][a-z0-9_]*', pkg) and pkg not in ALLOWED_PACKAGES:
        raise TypeRefused(f'type {type_name!r} refused: package {pkg!r} is not one the '
                          f'pipeline uses ({", ".join(sorted(ALLOWED_PACKAGES))})')
    m = _TYPE_NAME.fullmatch(text)
    if m is None:
        raise TypeRefused(f'type {type_name!r} refused: not a message type name pkg/msg/Type')
    return m.group(1), m.group(2)



def _msg_file(type_name: str) -> Path:
    pkg, name = check_type_name(type_name)  # the allow-list, before any file is looked for
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    for prefix in [*prefixes, sys.prefix]:
        path = Path(prefix) / 'share' / pkg / 'msg' / f'{name}.msg'
        if path.is_file():
            return path
    raise BagError(f'no .msg definition of {type_name} under {prefixes + [sys.prefix]}')


def _field_types(type_name: str, text: str) -> set[str]:
    """The message types (``pkg/msg/Type``) that the fields of a .msg text use, parsed with
    rosbags' .msg grammar (relative names resolved in the package, as rosidl does)."""
    from rosbags.interfaces import Nodetype
    from rosbags.typesys import TypesysError, get_types_from_msg

    try:
        _, fields = get_types_from_msg(text, type_name)[type_name]
    except (TypesysError, KeyError) as exc:
        raise BagError(f'{type_name}: its .msg definition cannot be parsed ({exc})') from None
    used: set[str] = set()
    for _, desc in fields:
        node, rest = cast('tuple[Any, Any]', desc)
        if node in (Nodetype.ARRAY, Nodetype.SEQUENCE):  # (element, length): the element's
            node, rest = rest[0]                          # (node type, name)
        if node == Nodetype.NAME and isinstance(rest, str):
            used.add(rest)
    return used


def message_definition(type_name: str) -> str:
    """The rosbag2 ``ros2msg`` schema text of ``pkg/msg/Type`` with its dependencies.

    The text rosbag2 itself writes (rosbag2_cpp's LocalMessageDefinitionSource): the
    installed .msg file as it is, then each type it uses, depth first, in sorted order, once,
    each after a newline, a line of 80 ``=`` and ``MSG: pkg/Type``. The field types come from
    rosbags' .msg parser; every type passes the allow-list (:func:`check_type_name`) before
    its file is looked for.

    Raises :class:`TypeRefused` for a type outside :data:`ALLOWED_PACKAGES`.
    """
    seen: set[str] = set()

    def text_of(name: str, depth: int) -> str:
        if depth > MAX_DEFINITION_DEPTH:
            raise BagError(f'{type_name}: definitions nested deeper than '
                           f'{MAX_DEFINITION_DEPTH} types')
        text = _msg_file(name).read_text(encoding='utf-8')
        for dep in sorted(_field_types(name, text), key=lambda n: n.replace('/msg/', '/')):
            if dep not in seen:
                seen.add(dep)
                text += ('\n' + '=' * 80 + f"\nMSG: {dep.replace('/msg/', '/')}\n"
                         + text_of(dep, depth + 1))
        return text

    check_type_name(type_name)
    return text_of(type_name, 1)
