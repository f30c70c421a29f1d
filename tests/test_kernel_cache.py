"""numba keys a cached kernel on the file that defines it alone: a kernel that compiles in
another module's functions keeps that module's hash, so that a change there changes its
own file and its cache is rebuilt (a filled cache would otherwise run the old code)."""

import hashlib
from pathlib import Path

import pytest

from interval_planner import _fuel_kernels, _kernels, _kernels_3d
from interval_planner.aircraft import fuel


def sha256(module) -> str:
    return hashlib.sha256(Path(module.__file__).read_bytes()).hexdigest()


@pytest.mark.parametrize('dependent, constant, source', [
    (_kernels_3d, 'KERNELS_SOURCE_SHA256', _kernels),
    (fuel, 'FUEL_KERNELS_SOURCE_SHA256', _fuel_kernels)])
def test_a_kernel_module_carries_the_hash_of_what_it_compiles_in(dependent, constant, source):
    assert getattr(dependent, constant) == sha256(source), (
        f'{Path(source.__file__).name} changed: set {constant} in '
        f'{Path(dependent.__file__).name} to its new SHA-256, {sha256(source)}')


def test_no_other_kernel_module_compiles_in_another():
    """Every module with kernels that imports another's is listed above."""
    root = Path(_kernels.__file__).parent
    found = set()
    for path in root.rglob('*.py'):
        text = path.read_text()
        if '@njit' in text and any(f'import {m}' in text or f'{m} import' in text
                                   for m in ('_kernels', '_fuel_kernels', '_kernels_3d')):
            found.add(path.relative_to(root).as_posix())
    assert found <= {'_kernels_3d.py', 'aircraft/fuel.py', 'warm.py'}, found
