"""The compiled kernels' cache folder follows every source of the kernels' rooms: a change in
a file a kernel only calls into gives a new folder (numba alone checks the defining file)."""

from __future__ import annotations

import os
import subprocess
import sys

from antiswing import kernel_cache


def test_a_change_in_any_source_of_the_rooms_changes_the_folder(tmp_path, monkeypatch):
    room = tmp_path / "fake_room"
    (room / "effects").mkdir(parents=True)
    (room / "__init__.py").write_text("")
    (room / "model.py").write_text("def f(x):\n    return x\n")
    (room / "effects" / "drag.py").write_text("K = 1.0\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(kernel_cache, "ROOMS", ("fake_room",))
    first = kernel_cache.sources_digest()
    (room / "effects" / "drag.py").write_text("K = 2.0\n")     # a callee, one folder down
    second = kernel_cache.sources_digest()
    assert first != second
    (room / "effects" / "drag.py").write_text("K = 1.0\n")
    assert kernel_cache.sources_digest() == first


def test_the_folder_is_inside_a_given_one_and_an_inherited_one_is_kept(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    chosen = kernel_cache.folder()
    assert chosen == os.path.join(tmp_path, kernel_cache.PREFIX + kernel_cache.sources_digest())
    monkeypatch.setenv("NUMBA_CACHE_DIR", chosen)            # what a child process is handed
    assert kernel_cache.folder() == chosen


def test_numba_caches_into_the_folder_of_these_sources(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    code = ("import antiswing.sim.model, numba, os; "
            "print(numba.config.CACHE_DIR); print(os.environ['NUMBA_CACHE_DIR'])")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True).stdout.split()
    expected = os.path.join(tmp_path, kernel_cache.PREFIX + kernel_cache.sources_digest())
    assert out == [expected, expected]
