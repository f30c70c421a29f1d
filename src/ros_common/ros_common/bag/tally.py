"""What a recorder received, wrote and, where it can tell, missed, per topic (no rclpy).

A subscription counts what reaches it; what a publisher sent before the two had matched
never reaches it and cannot be counted that way. DDS numbers every message of a publisher
(the ``publication_sequence_number`` of the message info, 1 for its first): where a topic
had one publisher, the numbers received tell how many it sent before the first one that
arrived (``before``: sent before the recorder matched it) and how many are missing in
between (``gaps``: lost while recording). Where a topic had several publishers (their
numbers interleave), a publisher's numbers went back (a new publisher), or nothing arrived,
the recorder cannot know what it missed, and says so instead of claiming nothing was lost.
"""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ['TopicTally', 'Tally']


@dataclass
class TopicTally:
    """One topic: messages received, the sequence numbers seen, the most publishers."""

    received: int = 0
    first_seq: int | None = None
    last_seq: int | None = None
    most_publishers: int = 0
    #: Whether the sequence numbers can be read as one publisher's (see the module).
    countable: bool = True

    def saw_publishers(self, count: int) -> None:
        """The subscription had ``count`` matched publishers."""
        self.most_publishers = max(self.most_publishers, count)
        if count > 1:
            self.countable = False

    def on_message(self, seq: int | None, publishers: int) -> None:
        """A message arrived with publication sequence number ``seq`` (None: not known)
        while the subscription had ``publishers`` matched publishers."""
        self.received += 1
        self.saw_publishers(publishers)
        if not isinstance(seq, int) or seq < 1 or (
                self.last_seq is not None and seq <= self.last_seq):
            self.countable = False
        if self.first_seq is None:
            self.first_seq = seq
        self.last_seq = seq

    @property
    def known(self) -> bool:
        """Whether ``before`` and ``gaps`` are known."""
        return self.countable and self.received > 0 and self.first_seq is not None

    @property
    def before(self) -> int | None:
        """Messages its publisher sent before the first one received; None: unknown."""
        return self.first_seq - 1 if self.known and self.first_seq is not None else None

    @property
    def gaps(self) -> int | None:
        """Messages missing between the first and the last received; None: unknown."""
        if not self.known or self.first_seq is None or self.last_seq is None:
            return None
        return self.last_seq - self.first_seq + 1 - self.received

    def why_unknown(self) -> str:
        if self.received == 0:
            return 'nothing received'
        if self.most_publishers > 1:
            return f'{self.most_publishers} publishers'
        return 'sequence numbers not from one publisher'


@dataclass
class Tally:
    """Every topic's :class:`TopicTally`, and the report of a finished recording."""

    topics: dict[str, TopicTally] = field(default_factory=dict)

    def add(self, topic: str) -> TopicTally:
        return self.topics.setdefault(topic, TopicTally())

    def not_written(self, written: dict[str, int]) -> dict[str, int]:
        """Per topic, messages received but not written (only topics where any were)."""
        return {t: n.received - written.get(t, 0) for t, n in self.topics.items()
                if n.received != written.get(t, 0)}

    def lost(self) -> dict[str, int]:
        """Messages missing between received ones (lost while recording), per topic."""
        return {t: n.gaps for t, n in self.topics.items() if n.gaps}

    def report(self, written: dict[str, int]) -> str:
        """One line: written per topic, whether that is all that was received, what is
        known to be missing and where that cannot be known."""
        counts = ', '.join(f'{t} {written.get(t, 0)}' for t in sorted(self.topics)) \
            or 'nothing'
        line = (f'{counts}; written = received on every topic: '
                f'{not self.not_written(written)}')
        before = {t: n.before for t, n in sorted(self.topics.items()) if n.before}
        lost = self.lost()
        unknown = [f'{t} ({n.why_unknown()})' for t, n in sorted(self.topics.items())
                   if not n.known]
        line += '; missed, by publication sequence number: ' + (', '.join(
            [f'{t} {k} sent before the recorder matched' for t, k in before.items()]
            + [f'{t} {k} lost while recording' for t, k in sorted(lost.items())]) or 'none')
        if unknown:
            line += f'; what was missed cannot be known on {", ".join(unknown)}'
        return line
