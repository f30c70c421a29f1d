"""The readers as backends (issue item 5): one registry detects a file's format by its
signature and opens it by one contract; unknown and mixed files are refused in one line; no
module imports another that imports it back."""

import ast
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import random_ensemble
from wind_ingest import ForecastFileError, write_netcdf
from wind_ingest import backends as registry
from wind_ingest import cli as ingest_cli
from wind_ingest.backends import BACKENDS, Backend, file_format, open_forecast
from wind_ingest.load import load_forecast

ROOT = Path(__file__).parent.parent
DATA = Path(__file__).parent / 'data'
GFS = DATA / 'gfs_250hPa_uv_gh.grib2'
UV = DATA / 'ecmwf_oper_uv_pl_20111215T12_step12_metview.grib'

#: Signatures of each format: (first bytes, format).
SIGNATURES = [
    (b'GRIB\x00\x00\x00\x02', 'grib'),  # GRIB2 (edition in byte 8)
    (b'GRIB\x00\x00\x10\x01', 'grib'),  # GRIB1
    (b'\x00\x00\x00\x40GRIB', 'grib'),  # a record length before the message
    (b'CDF\x01\x00\x00\x00\x00', 'netcdf'),  # NetCDF-3 classic
    (b'CDF\x02\x00\x00\x00\x00', 'netcdf'),  # 64-bit offset
    (b'CDF\x05\x00\x00\x00\x00', 'netcdf'),  # 64-bit data
    (b'\x89HDF\r\n\x1a\n', 'netcdf'),  # NetCDF-4 (HDF5)
]


@pytest.mark.parametrize(('head', 'name'), SIGNATURES)
def test_the_registry_detects_each_format_by_its_signature(tmp_path, head, name):
    path = tmp_path / 'forecast.bin'  # the name says nothing: the bytes decide
    path.write_bytes(head + bytes(64))
    assert file_format(path) == name
    assert registry.backend(path).name == name
    assert [b.name for b in BACKENDS if b.detect(head)] == [name]


@pytest.mark.parametrize('fmt', ['NETCDF4', 'NETCDF3_CLASSIC', 'NETCDF3_64BIT_OFFSET',
                                 'NETCDF3_64BIT_DATA'])
def test_real_files_are_detected(tmp_path, fmt):
    path = tmp_path / 'winds.grib'  # a misleading name
    write_netcdf(random_ensemble(np.random.default_rng(1), n_members=2), path, format=fmt)
    assert file_format(path) == 'netcdf'
    assert file_format(GFS) == file_format(UV) == 'grib'


@pytest.mark.parametrize(('content', 'kind'), [
    (b'root:x:0:0:root:/root:/bin/bash\n', 'text'),
    (b'\x7fELF\x02\x01\x01\x00' + bytes(32), 'binary data'),
    (b'PK\x03\x04', 'binary data'),  # shorter than a signature
])
def test_an_unknown_format_is_refused_naming_the_file_and_the_known_formats(tmp_path, content,
                                                                              kind):
    path = tmp_path / 'forecast.grib2'
    path.write_bytes(content)
    expected = f'{path}: neither GRIB nor NetCDF (it starts with {kind})'
    for read in (file_format, load_forecast, open_forecast, registry.inspect):
        with pytest.raises(ForecastFileError) as info:
            read(path)
        assert str(info.value) == expected  # one line, without the file's bytes


def test_an_empty_file_is_refused_naming_the_known_formats(tmp_path):
    path = tmp_path / 'empty.nc'
    path.write_bytes(b'')
    with pytest.raises(ForecastFileError) as info:
        file_format(path)
    assert str(info.value) == f'{path}: empty file, expected GRIB or NetCDF'


def test_files_of_two_formats_are_refused(tmp_path):
    nc = tmp_path / 'a.nc'
    write_netcdf(random_ensemble(np.random.default_rng(2), n_members=2), nc)
    for paths in ([nc, UV], [UV, nc]):
        with pytest.raises(ForecastFileError) as info:
            open_forecast(paths, 250)
        assert str(info.value) == (f'{paths[0]} + {paths[1]}: files mix GRIB and NetCDF; '
                                   'give one format')


def test_every_backend_keeps_the_contract():
    names = [b.name for b in BACKENDS]
    assert len(set(names)) == len(names) == 2
    for entry in BACKENDS:
        module = entry.open_steps.__module__
        assert module == f'wind_ingest.backends.{entry.name}'
        assert entry.detect.__module__ == module
        assert entry.inspect.__module__ in (module, f'{module}_inspect')  # named after it
        assert not entry.detect(b'')  # an empty file is no format


def test_a_format_is_one_backend_and_one_registry_entry(tmp_path, monkeypatch, capsys):
    """A new backend needs no change elsewhere: detection, refusals, the loaders and the
    inspect command all follow the registry."""
    path = tmp_path / 'winds.zarr'
    path.write_bytes(b'ZARR\x00\x00\x00\x01')
    ens = random_ensemble(np.random.default_rng(4), n_members=2)
    calls = []

    def open_steps(paths, level_hpa=None, area=None, valid_time=None, *, geostrophic=False,
                   timeout_s=1.0, runs='one'):
        calls.append((paths, level_hpa, area, valid_time, geostrophic))
        return [ens]

    zarr = Backend('zarr', 'Zarr', lambda head: head.startswith(b'ZARR'), open_steps,
                   lambda p: [f'{p}: Zarr, 1 step'])
    monkeypatch.setattr(registry, 'BACKENDS', (*BACKENDS, zarr))
    assert file_format(path) == 'zarr'
    got = load_forecast(path, 250, valid_time='2016-01-09T00:00Z')
    for name in ('lat_deg', 'lon_deg', 'east_mps', 'north_mps'):  # the backend's ensemble
        np.testing.assert_array_equal(getattr(got, name), getattr(ens, name))
    assert (got.valid_times, got.forecast_id, got.attributes) == \
        (ens.valid_times, ens.forecast_id, ens.attributes)
    assert calls == [([str(path)], 250, None, '2016-01-09T00:00Z', False)]
    assert ingest_cli.main(['inspect', str(path)]) == 0
    assert capsys.readouterr().out == f'{path}: Zarr, 1 step\n'
    text = tmp_path / 'notes.txt'
    text.write_text('no forecast\n')
    with pytest.raises(ForecastFileError, match=r'notes.txt: none of GRIB, NetCDF or Zarr '
                                                r'\(it starts with text\)$'):
        file_format(text)
    with pytest.raises(ForecastFileError, match='files mix GRIB and Zarr; give one format'):
        load_forecast([path, UV])


def _imports():
    """Module -> (project modules it imports at module level, in functions), for every module
    of the project's packages (src/*/<package>/)."""
    modules = {}
    for init in sorted(ROOT.glob('src/*/*/__init__.py')):
        base = init.parent.parent
        for file in sorted(init.parent.rglob('*.py')):
            name = '.'.join(file.relative_to(base).with_suffix('').parts)
            modules[name.removesuffix('.__init__')] = file
    edges = {}
    for name, file in modules.items():
        package = name if file.name == '__init__.py' else name.rpartition('.')[0]
        top, nested = set(), set()

        def visit(node, in_function, name=name, package=package, top=top, nested=nested):
            for child in ast.iter_child_nodes(node):
                inner = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef,
                                                          ast.Lambda))
                targets = []
                if isinstance(child, ast.Import):
                    targets = [alias.name for alias in child.names]
                elif isinstance(child, ast.ImportFrom):
                    source = child.module or ''
                    if child.level:
                        parts = package.split('.')[:len(package.split('.')) - child.level + 1]
                        source = '.'.join(parts + ([source] if source else []))
                    # `from package import module` imports the module; a name, its module
                    targets = [f'{source}.{alias.name}' if f'{source}.{alias.name}' in modules
                               else source for alias in child.names]
                for target in targets:
                    while target and target not in modules:
                        target = target.rpartition('.')[0]
                    if target and target != name:
                        (nested if inner else top).add(target)
                visit(child, inner)

        visit(ast.parse(file.read_text()), False)
        edges[name] = (top, nested)
    return edges


def _cycle(graph):
    """One import cycle of ``graph`` as a list of modules, or None."""
    state: dict = {}

    def walk(node, path):
        state[node] = 'open'
        for other in sorted(graph[node]):
            if state.get(other) == 'open':
                return path[path.index(other):] + [other]
            if other not in state and (found := walk(other, [*path, other])):
                return found
        state[node] = 'done'
        return None

    for start in sorted(graph):
        if start not in state and (found := walk(start, [start])):
            return found
    return None


def test_no_import_cycle_anywhere():
    """Among the modules of src/*/, neither module-level imports nor those inside functions
    close a cycle (a module that imports one that imports it back)."""
    edges = _imports()
    assert 'wind_ingest.backends.isolate' in edges
    assert _cycle({m: top for m, (top, _) in edges.items()}) is None
    assert _cycle({m: top | nested for m, (top, nested) in edges.items()}) is None


def test_the_sandbox_knows_no_format():
    edges = _imports()
    sandbox = {'wind_ingest.backends.isolate', 'wind_ingest.backends.frames'}  # and its wire
    for module in sandbox:
        top, nested = edges[module]
        assert not {m for m in top | nested if m.startswith('wind_ingest.backends')} - sandbox
    for entry in BACKENDS:  # a backend imports, of the readers, the sandbox and its own parts
        name = f'wind_ingest.backends.{entry.name}'
        top, nested = edges[name]
        assert {m for m in top | nested if (m.startswith('wind_ingest.backends')
                                            and not m.startswith(f'{name}_'))
                or m == 'wind_ingest.load'} == {'wind_ingest.backends.isolate'}
    for name in ('isolate.py', 'frames.py'):
        _no_format_words(ROOT / 'src/wind_ingest/wind_ingest/backends' / name)


def _no_format_words(path):
    tree = ast.parse(path.read_text())
    docstrings = {id(node.body[0].value) for node in ast.walk(tree)
                  if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef))
                  and node.body and isinstance(node.body[0], ast.Expr)}
    words = [node.value for node in ast.walk(tree)
             if isinstance(node, ast.Constant) and isinstance(node.value, str)
             and id(node) not in docstrings]
    words += [node.id for node in ast.walk(tree) if isinstance(node, ast.Name)]
    words += [node.attr for node in ast.walk(tree) if isinstance(node, ast.Attribute)]
    words += [alias.name for node in ast.walk(tree)
              if isinstance(node, (ast.Import, ast.ImportFrom)) for alias in node.names]
    for format_word in ('grib', 'netcdf', 'eccodes', 'hdf', 'centre', 'edition'):
        assert not [w for w in words if format_word in w.lower()], format_word
