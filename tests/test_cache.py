"""The disk cache of operating points and turbulence kernels (flexgust_ros/cache.py)."""
import os
import pickle

import numpy as np
import pytest

from flexgust_ros import cache


@pytest.fixture
def cache_in(tmp_path, monkeypatch):
    where = tmp_path / 'cache'
    monkeypatch.setenv(cache.ENV, str(where))
    return where


def _entries(where):
    return sorted(p.name for p in where.glob('*' + '.pickle')) if where.exists() else []


def test_a_second_build_with_the_same_inputs_is_loaded_not_built(cache_in):
    calls = []

    def build():
        calls.append(1)
        return {'value': np.arange(5.0)}

    first, hit1 = cache.cached('thing', ('a', 1.0), build)
    second, hit2 = cache.cached('thing', ('a', 1.0), build)
    assert (hit1, hit2) == (False, True) and len(calls) == 1
    np.testing.assert_array_equal(first['value'], second['value'])
    assert len(_entries(cache_in)) == 1
    _, hit3 = cache.cached('thing', ('a', 2.0), build)   # other inputs: built again, kept beside
    assert not hit3 and len(calls) == 2 and len(_entries(cache_in)) == 2


def test_the_key_changes_with_the_code_the_kind_and_the_inputs(monkeypatch):
    key = cache.entry_key('thing', (1, 2.0))
    assert cache.entry_key('thing', (1, 2.0)) == key
    assert cache.entry_key('other', (1, 2.0)) != key
    assert cache.entry_key('thing', (1, 2.0000000000000004)) != key
    monkeypatch.setattr(cache, 'code_digest', lambda: 'an edited package')
    assert cache.entry_key('thing', (1, 2.0)) != key


def test_off_builds_every_time_and_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.setenv(cache.ENV, 'off')
    assert cache.cache_dir() is None
    calls = []
    for _ in range(2):
        assert cache.cached('thing', 1, lambda: calls.append(1) or 'x') == ('x', False)
    assert len(calls) == 2


def test_a_torn_entry_is_rebuilt_and_rewritten(cache_in):
    cache.cached('thing', 1, lambda: 'right')
    (entry,) = cache_in.glob('*.pickle')
    entry.write_bytes(pickle.dumps('right')[:5])            # a writer killed mid-file
    assert cache.cached('thing', 1, lambda: 'right') == ('right', False)
    assert cache.cached('thing', 1, lambda: 'wrong') == ('right', True)


def test_a_failing_build_raises_and_stores_nothing(cache_in):
    from flexgust_ros.errors import TrimError

    def build():
        raise TrimError('no trim at 9000 lb')

    with pytest.raises(TrimError, match='9000 lb'):
        cache.cached('thing', 1, build)
    assert _entries(cache_in) == []


def test_an_unwritable_cache_costs_the_build_not_the_result(tmp_path, monkeypatch):
    blocker = tmp_path / 'a file'
    blocker.write_text('not a directory')
    monkeypatch.setenv(cache.ENV, str(blocker / 'cache'))
    assert cache.cached('thing', 1, lambda: 'value') == ('value', False)


def test_the_least_recently_used_entries_go_first_above_the_size_bound(cache_in):
    for k in range(4):
        cache.cached('thing', k, lambda: bytes(1000))
    paths = {k: cache_in / (cache.entry_key('thing', k) + '.pickle') for k in range(4)}
    for k, p in paths.items():
        os.utime(p, (1000.0 + k, 1000.0 + k))
    os.utime(paths[0], (2000.0, 2000.0))                   # entry 0 used last
    size = paths[0].stat().st_size
    cache._trim(cache_in, max_bytes=2 * size)
    assert sorted(k for k, p in paths.items() if p.exists()) == [0, 3]


def test_a_simulator_from_the_cache_is_bit_for_bit_the_solved_one(cache_in):
    """Given the paper's aircraft in non-uniform turbulence, a simulator built with an empty cache
    and one built from it give the same loads bit for bit; the second loads both the operating
    point and the turbulence kernels."""
    from flexgust_ros.config import load_aircraft
    from flexgust_ros.simulation import SimulationSettings, TurbulenceModel, TurbulenceSettings, build_simulator

    settings = SimulationSettings(dt_s=0.05, turbulence=TurbulenceSettings(model=TurbulenceModel.NON_UNIFORM,
                                                                          sigma_mps=0.3048, seed=7))
    runs = []
    for _ in range(2):
        sim = build_simulator(load_aircraft(), settings)
        runs.append((sim.operating_point.timings_s, sim.run(400).loads))
    assert 'modes' in runs[0][0] and set(runs[1][0]) == {'cache_load'}
    assert [p.split('-')[0] for p in _entries(cache_in)] == ['operating', 'turbulence']
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
