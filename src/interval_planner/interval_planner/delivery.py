"""The request delivery contract, without ROS: acknowledgements, duplicates, a journal.

Contract (docs/ground-station.md, "Requests"): a request that the planner takes is acknowledged on
``/plan/ack`` ('accepted') and gets exactly one TrajectoryInterval on ``/plan/result``, ok or
error; a request it refuses gets an error result (no ack) whenever its ``request_id`` can
be read. A request sent again with the same ``request_id`` and ``stamp_ns`` (a client that
missed the ack retries) is acknowledged 'duplicate' and not planned twice. With a journal
(the node's ``state_file``), standing requests and taken one-offs that are not answered yet
survive a planner restart: the new process plans them on the next intervals.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from collections import OrderedDict

from interval_planner.wire import PlanRequest, request_from_doc, request_to_doc
from msgs_json import MessageError, decode, encode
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

    def add(self, request_id: str, stamp_ns: int) -> bool:
        """Record a request; False if it was seen before (a duplicate)."""
        key = (request_id, int(stamp_ns))
        if key in self._seen:
            self._seen.move_to_end(key)
            return False
        self._seen[key] = None
        while len(self._seen) > self.capacity:
            self._seen.popitem(last=False)
        return True


class Journal:
    """Requests that must outlive the process, in a JSON file replaced atomically.

    The file holds a list of PlanRequest documents (the contract's own format, validated on
    reading): the standing requests and the one-offs taken but not answered yet.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = os.fspath(path)
        self._docs: OrderedDict[str, dict] = OrderedDict()

    def load(self) -> tuple[list[PlanRequest], list[str]]:
        """The journal's requests, and one line per entry that could not be read."""
        problems: list[str] = []
        try:
            with open_regular(self.path) as f:  # a FIFO here must not block the node
                entries = json.loads(f.read().decode('utf-8'))
        except ForecastFileError as exc:
            if not os.path.exists(self.path):
                return [], []
            return [], [f'unreadable journal ({exc}); starting empty']
        except (OSError, ValueError) as exc:
            return [], [f'{self.path}: unreadable journal ({exc}); starting empty']
        if not isinstance(entries, list):
            return [], [f'{self.path}: expected a list of PlanRequest documents']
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

    def write(self, requests: list[PlanRequest]) -> None:
        """Make the journal hold exactly ``requests`` (written only when that changes)."""
        docs = OrderedDict((r.request_id, json.loads(encode(request_to_doc(r, stamp_ns=0))))
                           for r in requests)
        if docs != self._docs:
            self._docs = docs
            self._save()

    def _save(self) -> None:
        folder = os.path.dirname(os.path.abspath(self.path))
        fd, tmp = tempfile.mkstemp(prefix='.journal-', dir=folder)
        try:
            with os.fdopen(fd, 'w', encoding='utf-8') as f:
                json.dump(list(self._docs.values()), f)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, self.path)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise
