"""The recorder's message definitions and QoS through rosbags (issue 15, item 6).

- ``message_definition`` gives the text rosbag2 itself writes: checked against an independent
  transcription of rosbag2_cpp's LocalMessageDefinitionSource (its field-type regular
  expression, sorted dependencies, depth first, each after a newline and the delimiter) for
  every message type of the allowed packages, and against rosbags' own type store (the text
  parses, with rosbags, to exactly its types);
- ``TopicQos`` reads and writes ``offered_qos_profiles`` through rosbags (rosbag2 metadata
  versions 8 and 9, the golden bags' form), and a hostile string gives None, not an error;
- the allow-list stands in front of every definition file, dependencies included.
"""

import os
import re
import sys
from pathlib import Path

import pytest
from rosbags.rosbag2.metadata import dump_qos_v8, parse_qos
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from ros_common.bag import ALLOWED_PACKAGES, TopicQos, TypeRefused, message_definition
from ros_common.bag import definitions as bagdefs

BAGS = sorted((Path(__file__).resolve().parents[1] / 'bags').glob('*.mcap'))
PIPELINE_TYPES = ['std_msgs/msg/String', 'nav_msgs/msg/Path',
                  'diagnostic_msgs/msg/DiagnosticArray']

# rosbag2_cpp/src/rosbag2_cpp/message_definitions/local_message_definition_source.cpp
_ROSBAG2_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_ROSBAG2_PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16',
                       'uint16', 'int32', 'uint32', 'int64', 'uint64', 'string'}


def share_dir(pkg: str) -> Path:
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    for prefix in [*prefixes, sys.prefix]:
        if (Path(prefix) / 'share' / pkg / 'msg').is_dir():
            return Path(prefix) / 'share' / pkg / 'msg'
    raise FileNotFoundError(pkg)


def rosbag2_full_text(type_name: str) -> str:
    """What rosbag2's LocalMessageDefinitionSource::get_full_text writes for a .msg type."""
    seen: set[str] = set()

    def append_recursive(name: str) -> str:
        pkg, short = name.split('/')[0], name.split('/')[-1]
        text = (share_dir(pkg) / f'{short}.msg').read_text(encoding='utf-8')
        deps = set()
        for m in _ROSBAG2_FIELD_TYPE.finditer(text):
            if m.group(1) not in _ROSBAG2_PRIMITIVES:
                deps.add(m.group(1) if '/' in m.group(1) else f'{pkg}/{m.group(1)}')
        for dep in sorted(deps):
            if dep not in seen:
                seen.add(dep)
                text += '\n' + '=' * 80 + f'\nMSG: {dep}\n' + append_recursive(dep)
        return text

    return append_recursive(type_name)


ALL_TYPES = sorted(f'{pkg}/msg/{f.stem}' for pkg in ALLOWED_PACKAGES
                   for f in share_dir(pkg).glob('*.msg'))


@pytest.mark.parametrize('type_name', ALL_TYPES)
def test_definitions_are_the_text_rosbag2_writes(type_name):
    assert message_definition(type_name) == rosbag2_full_text(type_name)


@pytest.mark.parametrize('type_name', PIPELINE_TYPES)
def test_definitions_describe_the_types_of_rosbags_type_store(type_name):
    """Not rosbags' ``generate_msgdef`` text (it drops the comments, qualifies every name and
    keeps field order), but the same types, field by field and constant by constant."""
    store = get_typestore(Stores.ROS2_JAZZY)
    text = message_definition(type_name)
    types = get_types_from_msg(text, type_name)
    assert type_name in types
    assert all(store.fielddefs[name] == fields for name, fields in types.items())
    generated, _ = store.generate_msgdef(type_name, ros_version=2)
    assert get_types_from_msg(generated, type_name) == types
    assert text.startswith((share_dir(type_name.split('/')[0])
                            / f"{type_name.split('/')[-1]}.msg").read_text(encoding='utf-8'))


def test_a_dependency_outside_the_allowed_packages_is_refused_before_its_file(
        tmp_path, monkeypatch):
    share = tmp_path / 'share'
    (share / 'std_msgs' / 'msg').mkdir(parents=True)
    (share / 'std_msgs' / 'msg' / 'Evil.msg').write_text('sensor_msgs/Imu imu\nstring s\n')
    (share / 'sensor_msgs' / 'msg').mkdir(parents=True)
    (share / 'sensor_msgs' / 'msg' / 'Imu.msg').write_text('float64 x\n')
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(tmp_path))
    looked_up = []
    real = bagdefs._msg_file
    monkeypatch.setattr(bagdefs, '_msg_file', lambda name: looked_up.append(name) or real(name))
    with pytest.raises(TypeRefused, match="package 'sensor_msgs'"):
        message_definition('std_msgs/msg/Evil')
    assert looked_up == ['std_msgs/msg/Evil', 'sensor_msgs/msg/Imu']  # refused inside lookup
    with pytest.raises(TypeRefused):
        bagdefs._msg_file('sensor_msgs/msg/Imu')


QOS = [TopicQos(), TopicQos(durability='transient_local', depth=1),
       TopicQos(reliability='best_effort', history='keep_all', depth=1000)]


@pytest.mark.parametrize('qos', QOS, ids=str)
def test_qos_round_trips_through_rosbags(qos):
    text = qos.to_yaml()
    assert TopicQos.from_yaml(text) == qos
    (profile,) = parse_qos(text)                            # rosbags reads what we write
    assert profile.durability.name.lower() == qos.durability
    assert profile.reliability.name.lower() == qos.reliability
    assert profile.depth == qos.depth
    assert text.splitlines()[0].startswith('- history: ')  # rosbag2's key order
    assert TopicQos.from_yaml(dump_qos_v8(parse_qos(text))) == qos  # version 8: numbers


def test_qos_of_several_publishers_and_of_the_golden_bags():
    latched, volatile = TopicQos(durability='transient_local', depth=1), TopicQos(depth=50)
    both = '\n'.join([latched.to_yaml(), volatile.to_yaml()])
    assert TopicQos.from_yaml(both) == TopicQos(durability='transient_local', depth=50)
    from mcap.reader import make_reader

    for path in BAGS:
        with open(path, 'rb') as f:
            for channel in make_reader(f).get_summary().channels.values():
                qos = TopicQos.from_yaml(channel.metadata['offered_qos_profiles'])
                assert qos is not None and qos.depth >= 1


@pytest.mark.parametrize('text', ['', 'x', '[[[[', '{a: 1}', '- 1\n- 2', '&a [*a]',
                                  '[{"history": 1}]', '- depth: [1]\n', 'y' * 100_000,
                                  # 5000 nested lists: 4 s to parse
                                  pytest.param('[' * 5000 + ']' * 5000, marks=pytest.mark.slow),
                                  '\x00\xff'])
def test_unreadable_qos_is_none(text):
    assert TopicQos.from_yaml(text) is None
