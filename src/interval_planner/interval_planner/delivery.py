"""The request delivery contract, without ROS: acknowledgements, duplicates, a journal.

Contract (docs/ground-station.md, "Requests"): a request that the planner takes is acknowledged on
``/plan/ack`` ('accepted') and gets exactly one TrajectoryInterval on ``/plan/result``, ok or
error; a request it refuses gets an error result (no ack) whenever its ``request_id`` can
be read. A request sent again with the same ``request_id`` and ``stamp_ns`` (a client that
missed the ack retries, or re-sends to a planner that restarted) is acknowledged 'duplicate'
and not planned twice. With a journal (the node's ``state_file``), standing requests and
taken one-offs that are not answered yet survive a planner restart, with their stamps: the
new process plans them on the next intervals, and the same request re-sent to it is a
duplicate. A journal that cannot be read is moved aside, never overwritten.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from collections import OrderedDict
from collections.abc import Mapping

from interval_planner.wire import PlanRequest, request_from_doc, request_to_doc
from msgs_json import MessageError, decode, encode
from msgs_json.files import write_json_atomically
from wind_ingest.errors import ForecastFileError
from wind_ingest.load import open_regular

__all__ = ['Journal', 'SeenRequests', 'ack_doc']


def ack_doc(request_id: str, request_stamp_ns: int, status: str, planner: str) -> dict:
    """The PlanAck document of a request the planner took ('accepted' or 'duplicate')."""
    return {'schema': 'msgs_json/PlanAck', 'version': 1, 'stamp_ns': time.time_ns(),
            'request_id': request_id, 'request_stamp_ns': int(request_stamp_ns),
            'status': status, 'planner': planner}


class SeenRequests:
    """The (request_id, stamp_ns) of the last ``capacity`` requests taken."""

    def __init__(self, capacity: int = 10000):
        self.capacity = capacity
        self._seen: OrderedDict[tuple[str, int], None] = OrderedDict()
        #: The stamp of the last request seen of each id (what the journal keeps).
        self._last: OrderedDict[str, int] = OrderedDict()

    def add(self, request_id: str, stamp_ns: int) -> bool:
        """Record a request; False if it was seen before (a duplicate)."""
        key = (request_id, int(stamp_ns))
        self._last[request_id] = key[1]
        self._last.move_to_end(request_id)
        while len(self._last) > self.capacity:
            self._last.popitem(last=False)
        if key in self._seen:
            self._seen.move_to_end(key)
            return False
        self._seen[key] = None
        while len(self._seen) > self.capacity:
            self._seen.popitem(last=False)
        return True

    def known(self, request_id: str, stamp_ns: int) -> bool:
        """Whether this request (id and stamp) was seen, without recording it."""
        return (request_id, int(stamp_ns)) in self._seen

    def stamp(self, request_id: str) -> int:
        """The ``stamp_ns`` of the last request seen with this id (0: none seen)."""
        return self._last.get(request_id, 0)


class Journal:
    """Requests that must outlive the process, in a JSON file replaced atomically.

    The file holds a list of PlanRequest documents (the contract's own format, validated on
    reading, each with the ``stamp_ns`` the planner took it with): the standing requests and
    the one-offs taken but not answered yet. ``path`` may start with ``~`` and hold
    ``$VARIABLES`` (expanded here: a YAML parameters file cannot); its folder is made on the
    first write. A file that cannot be read at all is moved aside (``PATH.unreadable-TIME``)
    and the journal starts empty; one that is read only in part is copied aside
    (:meth:`keep_aside`) before it is rewritten. Nothing is deleted.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = os.path.expandvars(os.path.expanduser(os.fspath(path)))
        self._docs: OrderedDict[str, dict] = OrderedDict()
        #: Why the journal must not be written (an unreadable file that stayed in place).
        self._frozen: str | None = None

    def load(self) -> tuple[list[PlanRequest], list[str]]:
        """The journal's requests, and one line per problem (an entry skipped, a journal
        that could not be read and where it was moved)."""
        problems: list[str] = []
        if not os.path.lexists(self.path):
            return [], []
        try:
            with open_regular(self.path) as f:  # a FIFO here must not block the node
                entries = json.loads(f.read().decode('utf-8'))
        except ForecastFileError as exc:  # names the path
            return [], [f'unreadable journal ({exc}); {self._move_aside()}; starting empty']
        except (OSError, ValueError) as exc:
            return [], [f'{self.path}: unreadable journal ({exc}); {self._move_aside()}; '
                        'starting empty']
        if not isinstance(entries, list):
            return [], [f'{self.path}: unreadable journal (expected a list of PlanRequest '
                        f'documents); {self._move_aside()}; starting empty']
        requests = []
        for k, entry in enumerate(entries):
            try:
                doc = decode(json.dumps(entry), 'msgs_json/PlanRequest')
                request = request_from_doc(doc)
            except (MessageError, TypeError, ValueError) as exc:
                problems.append(f'{self.path}: entry {k} skipped: {exc}')
                continue
            self._docs[request.request_id] = doc
            requests.append(request)
        return requests, problems

    def stamp(self, request_id: str) -> int:
        """The ``stamp_ns`` the journal read for a request (0: none)."""
        doc = self._docs.get(request_id)
        return int(doc.get('stamp_ns', 0)) if doc is not None else 0

    def keep_aside(self, why: str) -> str:
        """Copy the journal to ``PATH.WHY-TIME`` before it is rewritten without some of its
        entries: where it went, or why it could not be copied."""
        aside = self._aside_path(why)
        try:
            shutil.copyfile(self.path, aside)
        except OSError as exc:
            return f'could not be copied aside ({exc})'
        return f'the whole journal is kept as {aside}'

    def write(self, requests: list[PlanRequest], stamps: Mapping[str, int] | None = None
              ) -> None:
        """Make the journal hold exactly ``requests``, each with its stamp in ``stamps``
        (0 where none; written only when that changes)."""
        stamps = stamps or {}
        docs = OrderedDict((r.request_id, json.loads(encode(request_to_doc(
            r, stamp_ns=stamps.get(r.request_id, 0))))) for r in requests)
        if docs != self._docs:
            if self._frozen is not None:
                raise OSError(self._frozen)
            self._docs = docs
            self._save()

    def _aside_path(self, why: str) -> str:
        """A new name beside the journal (an earlier one is never replaced)."""
        base = f'{self.path}.{why}-{time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())}'
        aside, k = base, 0
        while os.path.lexists(aside):
            k += 1
            aside = f'{base}.{k}'
        return aside

    def _move_aside(self) -> str:
        """Move an unreadable journal out of the way (never deleted): where it went. If it
        cannot be moved, the journal is not written either (it would replace it)."""
        aside = self._aside_path('unreadable')
        try:
            os.rename(self.path, aside)
        except OSError as exc:
            self._frozen = f'{self.path} is unreadable and could not be moved aside ({exc})'
            return f'could not be moved aside ({exc}), so it is not written either'
        return f'moved aside to {aside}'

    def _save(self) -> None:
        write_json_atomically(self.path, list(self._docs.values()), '.journal-')
