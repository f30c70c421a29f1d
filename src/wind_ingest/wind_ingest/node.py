"""wind_ingest_node: publishes the ensemble forecast on /wind/ensemble (latched).

The source is a parameter: the built-in synthetic ensemble (default), forecast files (GRIB1,
GRIB2 or NetCDF), or a watched directory (its newest complete run, :mod:`wind_ingest.watch`),
read at a pressure level (or, with ``levels``, at several: one stack, EnsembleWindGrid
version 3, each level with its temperature where the files have it), cropped and resampled as
the parameters say. Every valid time is published in one document with a time axis
(``valid_time`` keeps one; the synthetic ensemble has ``synthetic_steps``). The node
republishes when the source changes: a parameter set at run time, or (``poll_period_s`` > 0)
a file whose modification time or size changed, or a newer complete run in the watched
directory (a problem there is one diagnostic line; the last good forecast stays published).

Any peer on the ROS domain can set parameters, so the files a running node opens are limited:
the ``file`` and ``directory`` parameters as given at start, and at run time only paths that
resolve (``..`` and symbolic links followed) inside the read-only ``data_dir``; other values
are refused with the reason (a watched directory's files must resolve inside it). Files are
read in a child process (see :mod:`wind_ingest.load`), and no error reports their content.
"""

from __future__ import annotations

import os
import sys
from typing import Any

from rcl_interfaces.msg import SetParametersResult
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from std_msgs.msg import String

from msgs_json import DEFAULT_MAX_BYTES, MessageError, encode
from ros_common.params import Param, declare_all
from ros_common.ros import LATCHED_QOS, Diagnostics, run_nodes
from ros_common.trust import TRUST_PARAMETERS, NodeTrust
from wind_ingest.access import refusal
from wind_ingest.errors import IngestError
from wind_ingest.grids import Area
from wind_ingest.levels import levels_refusal, parse_levels_hpa, stack_summary
from wind_ingest.load import load_stack
from wind_ingest.runs import DEFAULT_RUNS, RUNS
from wind_ingest.synthetic import SERIES_STEP_H, SyntheticJet, synthetic_series
from wind_ingest.times import parse_time
from wind_ingest.watch import COMPLETIONS, DirectoryWatch, WatchConfig, WatchError
from wind_ingest.wire import stack_to_doc

SOURCES = ('synthetic', 'file', 'directory')


#: The node's parameters; a run-time set of any but ``data_dir`` republishes the source.
PARAMETERS = (
    Param('source', 'string', 'synthetic', 'Where the ensemble comes from.', choices=SOURCES),
    Param('file', 'string', '', 'Forecast file(s) when source is "file": GRIB or NetCDF; '
          'several files separated by commas. At run time only the files given at start, or '
          'files inside data_dir.'),
    Param('directory', 'string', '', 'Watched directory when source is "directory": the '
          'newest complete run of its files matching pattern is published. At run time only '
          'the one given at start, or one inside data_dir.'),
    Param('pattern', 'string', '*', 'Glob of the watched files\' names (e.g. *.grib2).'),
    Param('completion', 'string', 'settle', 'When a watched file is complete: "settle" (a '
          '.done marker, or size unchanged for settle_s) or "marker" (only a marker).',
          choices=COMPLETIONS),
    Param('settle_s', 'double', 10.0, 'How long a watched file\'s size must stay unchanged '
          'to count as written [s].', range=(0.0, 86400.0)),
    Param('expect_steps', 'integer', 0, 'Valid times a complete watched run has at least; 0: '
          'not checked.', range=(0, 100000)),
    Param('expect_members', 'integer', 0, 'Members a complete watched run has at least; 0: '
          'not checked.', range=(0, 100000)),
    Param('data_dir', 'string', '', 'Directory inside which the "file" and "directory" '
          'parameters may name paths at run time; empty: only those given at start.',
          read_only=True),
    Param('level_hpa', 'double', 0.0, 'Pressure level [hPa]; 0 where the file has one.',
          range=(0.0, 1100.0)),
    Param('levels', 'string', '', 'Pressure levels published as one stack [hPa], e.g. '
          '"200,250,300", or "all" (every level the files have u and v at), each with its '
          'temperature t where the files have it; empty: one level (level_hpa), as before. '
          'Not with level_hpa, nor the synthetic source.', check=levels_refusal),
    Param('area', 'string', '', 'Crop to "LAT0,LAT1,LON0,LON1" [deg]; empty: whole grid.'),
    Param('resample_deg', 'double', 0.0, 'Resample to multiples of this step [deg]; 0: '
          'native spacing.', range=(0.0, 10.0)),
    Param('geostrophic', 'bool', False,
          'Derive geostrophic winds from geopotential (files without u/v).'),
    Param('valid_time', 'string', '', 'Publish only the step valid at this time (ISO 8601, '
          'e.g. 2016-01-09T06:00Z); empty: every valid time of the files.'),
    Param('runs', 'string', DEFAULT_RUNS, 'A valid time the files hold from several runs: '
          '"one" refuses it (naming the runs), "latest" reads it from its latest run.',
          choices=RUNS),
    Param('synthetic_steps', 'integer', 1, 'Valid times of the synthetic ensemble (its jet '
          'drifts east and strengthens from one to the next).', range=(1, 48),
          read_only=True),
    Param('synthetic_step_h', 'double', SERIES_STEP_H,
          'Hours between the synthetic valid times [h].', range=(0.5, 24.0)),
    Param('synthetic_seed', 'integer', SyntheticJet.seed, 'Seed of the synthetic ensemble.',
          range=(0, 2**31 - 1)),
    Param('synthetic_members', 'integer', SyntheticJet.n_members,
          'Members of the synthetic ensemble.', range=(1, 1000), read_only=True),
    Param('max_message_bytes', 'integer', DEFAULT_MAX_BYTES,
          'Largest ensemble document published [bytes]; a larger forecast is refused with its '
          'size (publish fewer valid times).', range=(1024, 2**31 - 1), read_only=True),
    Param('poll_period_s', 'double', 2.0,
          'Period of the check for a changed file or a new run in the directory [s]; 0 '
          'disables it.', range=(0.0, 3600.0)),
)


class WindIngestNode(Node):
    NODE_NAME = 'wind_ingest'
    PARAMETERS = (*PARAMETERS, *TRUST_PARAMETERS)

    def __init__(self, **kwargs: Any):
        super().__init__(self.NODE_NAME, **kwargs)
        declare_all(self, self.PARAMETERS)
        self.diagnostics = Diagnostics(self)
        self.trust = NodeTrust(self)  # signs what it publishes (signing_key)
        self.publisher = self.create_publisher(String, '/wind/ensemble', LATCHED_QOS)
        self._file_state = None
        data_dir = self.get_parameter('data_dir').value
        if data_dir and not os.path.isdir(data_dir):
            raise ParameterException(
                f"parameter 'data_dir' is {data_dir!r}, expected an existing directory",
                ['data_dir'])
        self._data_dir = os.path.realpath(data_dir) if data_dir else None
        self._start_files = {os.path.realpath(p) for p in
                             [*self._files(), self.get_parameter('directory').value] if p}
        self._watch: DirectoryWatch | None = None
        self._watch_said: str | None = None
        self.add_on_set_parameters_callback(self._guard_files)
        self.add_post_set_parameters_callback(lambda _params: self.publish_source())
        poll_s = self.get_parameter('poll_period_s').value
        if poll_s > 0:
            self.create_timer(poll_s, self._poll_file)
        self.publish_source()

    def _files(self, value: str | None = None) -> list[str]:
        value = self.get_parameter('file').value if value is None else value
        return [p.strip() for p in value.split(',') if p.strip()]

    def _guard_files(self, params) -> SetParametersResult:
        """Refuse a run-time ``file`` or ``directory`` outside what the node may open (see
        the module)."""
        for param in params:
            if param.name not in ('file', 'directory') or not isinstance(param.value, str):
                continue
            for path in (self._files(param.value) if param.name == 'file'
                         else [param.value] if param.value else []):
                reason = refusal(param.name, path, self._start_files, self._data_dir)
                if reason is not None:
                    return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _stat(self, paths):
        try:
            return tuple((os.stat(p).st_mtime_ns, os.stat(p).st_size) for p in paths)
        except OSError:
            return None

    def _poll_file(self):
        source = self.get_parameter('source').value
        if source == 'directory':
            self._watch_directory()
        elif source == 'file':
            state = self._stat(self._files())
            if state is not None and state != self._file_state:
                self.publish_source()

    def _read(self, paths):
        """The stack of the files: their levels (``levels``), or the one level."""
        v = {name: self.get_parameter(name).value for name in ('area', 'level_hpa', 'levels',
             'resample_deg', 'geostrophic', 'valid_time', 'runs')}
        return load_stack(paths, v['level_hpa'] or None, parse_levels_hpa(v['levels']),
                          Area.parse(v['area']) if v['area'] else None,
                          v['resample_deg'] or None, v['geostrophic'], v['valid_time'] or None,
                          runs=v['runs'])

    def _say(self, level, message: str) -> None:
        """Report a watch's state once, not on every poll."""
        if message != self._watch_said:
            self._watch_said = message
            self.diagnostics.report(level, message, source='directory')

    def _watch_directory(self, again: bool = False) -> None:
        """Scan the watched directory; publish its newest complete run when it is new (or,
        ``again``, the published run when nothing is newer: parameters changed)."""
        try:
            config = WatchConfig(*(self.get_parameter(name).value for name in (
                'directory', 'pattern', 'settle_s', 'completion', 'expect_steps',
                'expect_members')))
            if self._watch is None or self._watch.config != config:
                old, self._watch = self._watch, DirectoryWatch(config)
                if old and old.current and old.config.directory == config.directory:
                    self._watch.published(old.current)  # never an older run after it
            scan = self._watch.scan()
        except WatchError as exc:
            return self._say(Diagnostics.ERROR, f'cannot watch the directory: {exc}')
        run = scan.run or (self._watch.current if again else None)
        if run is None:
            if scan.lines:
                self._say(Diagnostics.WARN if scan.trouble else Diagnostics.OK,
                          '; '.join(scan.lines))
            return
        self._watch_said, count = None, self.diagnostics.counts['published']
        self.publish_source(run.paths)
        ok = self.diagnostics.counts['published'] > count
        (self._watch.published if ok else self._watch.failed)(run)

    def publish_source(self, run: tuple[str, ...] | None = None) -> None:
        """Read the configured source (of a watched directory: the files of ``run``, or a
        scan) and publish it; on failure keep what was published."""
        source = self.get_parameter('source').value
        if source == 'directory' and run is None:
            return self._watch_directory(again=True)
        try:
            if source == 'directory':
                stack = self._read(list(run or ()))
            elif source == 'file':
                paths = self._files()
                if not paths:
                    raise IngestError('source is "file" but parameter "file" is empty')
                self._file_state = self._stat(paths)
                stack = self._read(paths)
            else:
                if self.get_parameter('levels').value.strip():
                    raise IngestError('levels are read from files: the synthetic ensemble '
                                      'has one level (set levels to "")')
                ensemble = synthetic_series(SyntheticJet(
                    n_members=self.get_parameter('synthetic_members').value,
                    seed=self.get_parameter('synthetic_seed').value),
                    self.get_parameter('synthetic_steps').value,
                    self.get_parameter('synthetic_step_h').value)
                when = self.get_parameter('valid_time').value
                stack = (ensemble.at(parse_time(when, 'valid time')) if when else ensemble,)
            doc = stack_to_doc(stack)
            text = self.trust.sign(encode(doc, self.get_parameter('max_message_bytes').value))
        except (IngestError, MessageError, ValueError) as exc:
            self.diagnostics.report(Diagnostics.ERROR, f'cannot publish {source}: {exc}',
                                    source=source)
            return
        self.publisher.publish(String(data=text))
        self.diagnostics.counts['published'] += 1
        self.diagnostics.report(
            Diagnostics.OK, f'published {doc["forecast_id"]}: {stack_summary(stack)}',
            forecast_id=doc['forecast_id'], source=stack[0].source, bytes=len(text),
            steps=stack[0].n_steps, levels=len(stack))


def main(args: list[str] | None = None) -> int:
    return run_nodes([WindIngestNode], args)


if __name__ == '__main__':
    sys.exit(main())
