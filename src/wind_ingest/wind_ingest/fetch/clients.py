"""The two clients behind one interface (:class:`_Client`): ECMWF open data through
``ecmwf-opendata``, NOAA GFS/GEFS through ``herbie-data``; each request a :class:`_Piece`, and
each failure a :class:`_Failure` of one line that names the URL and what it answered (a
small probe of the URL where the client's own error says less)."""

from __future__ import annotations

import contextlib
import json
import os
import re
from collections.abc import Sequence
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

from wind_ingest.errors import FetchError
from wind_ingest.fetch.plan import LATEST_LOOKBACK_H, PARAMS, FetchPlan

#: The AWS open-data buckets of NOAA's models: a mirror's base URL replaces these.
_AWS = {'gfs': 'https://noaa-gfs-bdp-pds.s3.amazonaws.com',
        'gefs': 'https://noaa-gefs-pds.s3.amazonaws.com'}



class _Piece:
    """One request of a client: a step's fields of some members."""

    def __init__(self, label: str, step: int, members: tuple[int, ...], **request: Any):
        self.label, self.step, self.members, self.request = label, step, members, request



class _Failure(Exception):
    """A piece that failed: the line to report, and whether another try may succeed."""

    def __init__(self, text: str, transient: bool):
        super().__init__(text)
        self.transient = transient



def _first_line(exc: BaseException, most: int = 300) -> str:
    text = str(exc).strip().splitlines()
    line = text[0] if text else ''
    return line if len(line) <= most else line[:most] + '...'



class _Client:
    def __init__(self, plan: FetchPlan, temp: Path):
        self.plan, self.temp = plan, temp

    def latest(self) -> datetime:  # pragma: no cover - abstract
        raise NotImplementedError

    def pieces(self, run: datetime) -> list[_Piece]:  # pragma: no cover - abstract
        raise NotImplementedError

    def download(self, piece: _Piece, run: datetime, target: Path) -> str:
        raise NotImplementedError  # pragma: no cover - abstract



def _http_failure(exc: BaseException, url: str | None = None) -> _Failure | None:
    """A requests/urllib3 error as a _Failure (None for other errors)."""
    import requests
    response = getattr(exc, 'response', None)
    request = getattr(exc, 'request', None)
    where = getattr(response, 'url', None) or getattr(request, 'url', None) or url or '?'
    if isinstance(exc, requests.HTTPError) and response is not None:
        code = response.status_code
        if code == 404:
            return _Failure(f'{where} is not on the server (HTTP 404): not published (yet)',
                            False)
        return _Failure(f'{where} answered HTTP {code} {response.reason}, expected 200 or '
                        '206', code >= 500 or code in (408, 429))
    if isinstance(exc, (requests.ConnectionError, requests.exceptions.ChunkedEncodingError,
                        requests.Timeout)):
        return _Failure(f'{where} broke off {_broken(exc)}: a download that stopped halfway',
                        True)
    return None



def _broken(exc: BaseException) -> str:
    """How a connection broke off: ``after 256 of 512 bytes`` where urllib3 says so."""
    m = re.search(r'IncompleteRead\((\d+) bytes read, (\d+) more expected\)', str(exc))
    if m:
        got, more = int(m.group(1)), int(m.group(2))
        return f'after {got} of {got + more} bytes'
    return f'({_first_line(exc, 160)})'



def _probe(url: str, expected: str) -> str | None:
    """What ``url`` answers (one small range request), to name a client's failure against
    what was ``expected`` (``'GRIB'``): an HTTP status, an HTML page, a connection that
    breaks off; None when it answers data."""
    import requests
    try:
        with contextlib.closing(requests.get(url, headers={'Range': 'bytes=0-511'},
                                             timeout=30, stream=True)) as r:
            if r.status_code == 404:
                return f'{url} is not on the server (HTTP 404): not published (yet)'
            if r.status_code not in (200, 206):
                return f'{url} answered HTTP {r.status_code} {r.reason}, expected {expected}'
            head = next(r.iter_content(512), b'')
            if 'html' in r.headers.get('Content-Type', '') or head.lstrip().startswith(b'<'):
                return f'{url} answered an HTML page, expected {expected}'
            if r.status_code == 200 and int(r.headers.get('Content-Length', '0') or 0) > 512:
                return (f'{url} ignores byte ranges (HTTP 200 to a range request), expected '
                        f'206 and {expected}')
    except requests.RequestException as exc:
        return f'{url} broke off {_broken(exc)}: a download that stopped halfway'
    return None



class _Ecmwf(_Client):
    """ECMWF open data through ``ecmwf-opendata``."""

    def __init__(self, plan: FetchPlan, temp: Path):
        super().__init__(plan, temp)
        from ecmwf.opendata import Client
        # One try per request: the retries are this module's, per piece (the client's own
        # default is 500 tries two minutes apart).
        self.client = Client(source=plan.base_url or 'ecmwf', model='ifs',
                             resol=plan.product or plan.spec.product, maximum_retries=1,
                             retry_after=0)

    def _request(self, **extra) -> dict:
        p = self.plan
        return dict(stream=p.spec.stream, param=list(p.params),
                    levelist=[str(v) for v in p.levels_hpa], levtype='pl', **extra)

    def latest(self) -> datetime:
        kind = 'cf' if self.plan.spec.ensemble else 'fc'
        try:
            when = self.client.latest(self._request(type=kind, step=list(self.plan.steps_h)))
        except ValueError:
            raise FetchError(f'{self.plan.source}: no run with every step of the plan (up to '
                             f'{max(self.plan.steps_h)} h) at {self.client.url} in the last '
                             f'{LATEST_LOOKBACK_H} h') from None
        except Exception as exc:  # noqa: BLE001
            failure = _http_failure(exc)
            raise FetchError(f'{self.plan.source}: cannot find the latest run: '
                             f'{failure or _first_line(exc)}') from None
        return when.replace(tzinfo=UTC)

    def pieces(self, run: datetime) -> list[_Piece]:
        out = []
        members = self.plan.member_numbers
        for step in self.plan.steps_h:
            if not self.plan.spec.ensemble:
                out.append(_Piece(f'step {step} h', step, (0,), type='fc'))
                continue
            if 0 in members:
                out.append(_Piece(f'step {step} h, control', step, (0,), type='cf'))
            perturbed = tuple(m for m in members if m)
            if perturbed:
                out.append(_Piece(f'step {step} h, members {_span(perturbed)}', step,
                                  perturbed, type='pf', number=[str(m) for m in perturbed]))
        return out

    def _data_url(self, piece: _Piece, run: datetime) -> str:
        try:  # the client's own URL rule, for the message only
            urls = self.client._get_urls(date=f'{run:%Y%m%d}', time=run.hour,
                                         **self._request(step=piece.step, **piece.request)
                                         ).urls
            return str(urls[0])
        except Exception:  # noqa: BLE001
            return self.client.url

    def download(self, piece: _Piece, run: datetime, target: Path) -> str:
        try:
            result = self.client.retrieve(date=f'{run:%Y%m%d}', time=run.hour,
                                          target=str(target),
                                          **self._request(step=piece.step, **piece.request))
        except Exception as exc:  # noqa: BLE001 - the client's many kinds, named below
            url = self._data_url(piece, run)
            index = url.rsplit('.', 1)[0] + '.index'
            failure = _http_failure(exc, url)
            if failure is not None and 'broke off' not in str(failure):
                raise failure from None
            for candidate, what in ((index, 'an index of JSON lines'), (url, 'GRIB')):
                problem = _probe(candidate, what)
                if problem and not (failure is not None and 'broke off' in problem):
                    raise _Failure(problem, '404' not in problem) from None
            if failure is not None:
                raise failure from None
            if isinstance(exc, json.JSONDecodeError):
                raise _Failure(f'{index} is not an index of JSON lines ({exc})', True) from None
            if isinstance(exc, ValueError) and 'Cannot find index entries' in str(exc):
                raise _Failure(f'{index} lists none of the fields of the plan', False) from None
            if isinstance(exc, AssertionError):
                raise _Failure(f'the answer from {url} is not the byte ranges asked for '
                               f'({_first_line(exc) or "short or unexpected answer"}): a '
                               'download that stopped halfway', True) from None
            raise _Failure(f'{type(exc).__name__}: {_first_line(exc)} ({url})', True) from None
        urls = result.urls
        first = urls[0][0] if urls and isinstance(urls[0], tuple) else (urls[0] if urls
                                                                        else '?')
        return str(first)



def _span(numbers: Sequence[int]) -> str:
    if len(numbers) > 2 and list(numbers) == list(range(numbers[0], numbers[-1] + 1)):
        return f'{numbers[0]}-{numbers[-1]}'
    return ','.join(str(n) for n in numbers)



_HERBIE_CONFIG = """# written by wind_ingest.fetch: Herbie's defaults, no user templates
[default]
model = "gfs"
fxx = 0
save_dir = "{save_dir}"
overwrite = true
verbose = false
"""



def _import_herbie(temp: Path):
    """Import Herbie with a configuration directory of its own under ``temp`` (Herbie writes
    one on first import, prints a banner, and imports a ``custom_template.py`` it finds
    there): nothing of the user's ``~/.config/herbie`` is read or written. No network."""
    import sys
    if 'herbie' not in sys.modules:
        config = temp / 'herbie-config'
        config.mkdir(parents=True, exist_ok=True)
        (config / 'config.toml').write_text(
            _HERBIE_CONFIG.format(save_dir=str(temp / 'herbie')), encoding='utf-8')
        os.environ['HERBIE_CONFIG_PATH'] = str(config)
        os.environ.pop('HERBIE_SAVE_DIR', None)
    import herbie
    import herbie.models
    return herbie



def _herbie_template(herbie_models, model: str):
    """A Herbie model template (the class ``herbie.models`` holds for each model): the
    source's own template, with its URL on the AWS bucket moved to the base URL that the
    Herbie object carries (``mirror_url``)."""
    base_template = getattr(herbie_models, model)
    aws = _AWS[model]

    class template:  # noqa: N801 - Herbie calls ``<model>.template(self)``
        @staticmethod
        def template(self):
            base_template.template(self)
            url = self.SOURCES['aws']
            self.SOURCES = {'mirror': self.mirror_url.rstrip('/') + url[len(aws):]}
            self.LOCALFILE = url.rsplit('/', 1)[-1]

    return template



class _Noaa(_Client):
    """NOAA GFS/GEFS through ``herbie-data``."""

    def __init__(self, plan: FetchPlan, temp: Path):
        super().__init__(plan, temp)
        herbie = _import_herbie(temp)
        self.herbie = herbie
        self.model = f'wind_ingest_{plan.spec.stream}'
        setattr(herbie.models, self.model, _herbie_template(herbie.models, plan.spec.stream))
        self.base = (plan.base_url or _AWS[plan.spec.stream]).rstrip('/')
        names = '|'.join(PARAMS[p] for p in plan.params)
        levels = '|'.join(str(v) for v in plan.levels_hpa)
        self.search = f':(?:{names}):(?:{levels}) mb:'

    def _herbie(self, run: datetime, step: int, member: int | None):
        kwargs: dict[str, Any] = {}
        if member is not None:
            kwargs['member'] = member
        return self.herbie.Herbie(run.astimezone(UTC).replace(tzinfo=None), model=self.model,
                                  product=self.plan.product or self.plan.spec.product,
                                  fxx=step, mirror_url=self.base, priority=['mirror'],
                                  save_dir=str(self.temp / 'herbie'), overwrite=True,
                                  verbose=False, **kwargs)

    def latest(self) -> datetime:
        cycle = self.plan.spec.cycle_h
        now = datetime.now(UTC)
        start = now.replace(minute=0, second=0, microsecond=0,
                            hour=now.hour - now.hour % cycle)
        member = self.plan.member_numbers[0] if self.plan.spec.ensemble else None
        for k in range(LATEST_LOOKBACK_H // cycle + 1):
            run = start - timedelta(hours=k * cycle)
            try:
                h = self._herbie(run, max(self.plan.steps_h), member)
            except AssertionError:  # Herbie's 'date cannot be in the future', at the hour
                continue
            except Exception as exc:  # noqa: BLE001
                raise FetchError(f'{self.plan.source}: cannot find the latest run: '
                                 f'{type(exc).__name__}: {_first_line(exc)}') from None
            if h.grib is not None and h.idx is not None:
                return run
        raise FetchError(f'{self.plan.source}: no run with every step of the plan (up to '
                         f'{max(self.plan.steps_h)} h) at {self.base} in the last '
                         f'{LATEST_LOOKBACK_H} h')

    def pieces(self, run: datetime) -> list[_Piece]:
        out = []
        for step in self.plan.steps_h:
            if not self.plan.spec.ensemble:
                out.append(_Piece(f'step {step} h', step, (0,)))
                continue
            for m in self.plan.member_numbers:
                out.append(_Piece(f'step {step} h, member {m}', step, (m,), member=m))
        return out

    def download(self, piece: _Piece, run: datetime, target: Path) -> str:
        member = piece.request.get('member')
        try:
            h = self._herbie(run, piece.step, member)
        except Exception as exc:  # noqa: BLE001
            raise _Failure(f'herbie: {type(exc).__name__}: {_first_line(exc)}', False
                           ) from None
        url = str(self.base_url_of(h))
        if h.grib is None or h.idx is None:
            absent, kind = ((url, 'GRIB') if h.grib is None else (url + '.idx',
                                                                  'a wgrib2 index'))
            problem = _probe(absent, kind) or f'{absent} is not on the server (Herbie)'
            raise _Failure(problem, 'not on the server' not in problem)
        try:
            path = h.download(self.search, errors='raise', overwrite=True, verbose=False)
        except Exception as exc:  # noqa: BLE001 - the client's many kinds, named below
            failure = _http_failure(exc.__cause__ or exc, url)
            if failure is None or 'broke off' in str(failure):
                for candidate, what in ((str(h.idx), 'a wgrib2 index'), (url, 'GRIB')):
                    found = _probe(candidate, what)
                    if found and not (failure is not None and 'broke off' in found):
                        raise _Failure(found, '404' not in found) from None
            if failure is not None:
                raise failure from None
            text = _first_line(exc)
            if 'Processing failed' in text or 'Range request' in text:
                raise _Failure(f'{url}: {text}: a download that stopped halfway', True
                               ) from None
            raise _Failure(f'{type(exc).__name__}: {text} ({url})', True) from None
        if path is None or not Path(path).exists():
            raise _Failure(f'{h.idx} lists none of the fields of the plan '
                           f'(search {self.search!r})', False)
        os.replace(path, target)
        return url

    @staticmethod
    def base_url_of(h) -> str:
        return str(h.SOURCES.get('mirror', h.grib))
