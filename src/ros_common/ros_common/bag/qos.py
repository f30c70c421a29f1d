"""The QoS a topic was published with, as rosbag2 stores it (``offered_qos_profiles``)."""

from __future__ import annotations

from dataclasses import dataclass

#: ``offered_qos_profiles`` longer than this are not parsed (a profile takes ~400 bytes).
MAX_QOS_BYTES = 64 * 1024

_INFINITE = (2147483647, 4294967295)  # rmw_fastrtps' "infinite" duration (sec, nsec)


@dataclass(frozen=True)
class TopicQos:
    """The QoS a topic was published with (what a replayer offers again).

    The ``offered_qos_profiles`` text is read and written by rosbags (``parse_qos``, the
    YAML of rosbag2's metadata in its version-8 numbers or version-9 names, and
    ``dump_qos_v9``), not parsed here.
    """

    reliability: str = 'reliable'       # reliable | best_effort
    durability: str = 'volatile'        # volatile | transient_local
    history: str = 'keep_last'          # keep_last | keep_all
    depth: int = 10

    def to_yaml(self) -> str:
        """rosbag2's ``offered_qos_profiles``: a YAML list of one profile, its keys in the
        order rosbag2 (Jazzy, metadata version 9: policies by name) writes them; durations
        are the "infinite" that rosbag2 reads as RMW_DURATION_INFINITE."""
        from io import StringIO

        from rosbags.interfaces import (
            Qos,
            QosDurability,
            QosHistory,
            QosLiveliness,
            QosReliability,
            QosTime,
        )
        from rosbags.rosbag2.metadata import dump_qos_v9
        from ruamel.yaml import YAML

        infinite = QosTime(*_INFINITE)
        profile = Qos(QosHistory[self.history.upper()], self.depth,
                      QosReliability[self.reliability.upper()],
                      QosDurability[self.durability.upper()], infinite, infinite,
                      QosLiveliness.AUTOMATIC, infinite, False)
        out = StringIO()
        yaml = YAML(typ='safe')
        yaml.default_flow_style = False
        yaml.sort_base_mapping_type_on_output = False  # type: ignore[assignment]
        yaml.dump(dump_qos_v9([profile]), out)
        return out.getvalue().strip()

    @classmethod
    def from_yaml(cls, text: str) -> TopicQos | None:
        """The QoS of ``offered_qos_profiles`` (of rosbag2, rosbags or this module), or None
        when there is none or it cannot be read (the text comes from a file).

        With several profiles (several publishers), the topic is latched if any of them is,
        best effort if any of them is, and the deepest history is kept: what the recorder
        subscribes with."""
        if not text or not isinstance(text, str) or len(text) > MAX_QOS_BYTES:
            return None
        from rosbags.rosbag2.metadata import parse_qos

        try:
            profiles = parse_qos(text)
            values = [(p.reliability.name.lower(), p.durability.name.lower(),
                       p.history.name.lower(), p.depth) for p in profiles]
        except Exception:  # noqa: BLE001 - whatever a hostile string makes the YAML reader do
            return None
        if not values:
            return None
        default = cls()
        depths = [d for *_, d in values if isinstance(d, int) and not isinstance(d, bool)
                  and 0 <= d < 1 << 31]
        return cls(
            reliability=('best_effort' if any(r == 'best_effort' for r, *_ in values)
                         else default.reliability),
            durability=('transient_local' if any(d == 'transient_local' for _, d, *_ in values)
                        else default.durability),
            history=('keep_all' if any(h == 'keep_all' for *_, h, _ in values)
                     else default.history),
            depth=max(depths) if depths else default.depth)
