"""The warm-up of numba's cache (stewart.scenario.warmup): its marker, its key, when it starts."""

import json
import os
import subprocess
import sys
import textwrap

import pytest

from stewart.scenario import warmup


@pytest.fixture()
def cache(tmp_path, monkeypatch):
    monkeypatch.setattr(warmup, "_cache_dir", lambda: tmp_path)
    monkeypatch.delenv("STEWART_NO_WARMUP", raising=False)
    started = []
    monkeypatch.setattr(warmup.subprocess, "Popen", lambda *a, **k: started.append(a[0]))
    return tmp_path, started


def test_background_warmup_starts_once_on_a_cold_cache(cache, monkeypatch):
    folder, started = cache
    assert not warmup.is_warm()
    assert warmup.start_in_background() and started[0][1:] == ["-m", "stewart.scenario.warmup", "--background"]
    (folder / "warm.lock").write_text(str(__import__("os").getpid()))  # one is running: no second
    assert not warmup.start_in_background() and len(started) == 1
    (folder / "warm.lock").unlink()
    (folder / "warm.json").write_text(json.dumps({"key": warmup.cache_key()}))
    assert warmup.is_warm() and not warmup.start_in_background() and len(started) == 1
    (folder / "warm.json").write_text(json.dumps({"key": "other sources"}))  # an edit, an upgrade
    assert not warmup.is_warm()
    monkeypatch.setenv("STEWART_NO_WARMUP", "1")
    assert not warmup.start_in_background() and len(started) == 1


def test_cache_key_follows_the_numba_cache_folder(monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    a = warmup.cache_key()
    monkeypatch.setenv("NUMBA_CACHE_DIR", "/elsewhere")
    assert warmup.cache_key() != a and len(a) == 20


def test_warm_compiles_a_controller_loop_and_reports_it(cache):
    folder, _ = cache
    done = []
    out = warmup.warm(["pid"], progress=done.append)
    assert [(name, note) for name, _, note in out] == [("pid", "ok")] and done[0].startswith("pid")
    assert not (folder / "warm.json").exists()  # a partial warm-up writes no marker


def test_warm_fills_the_cache_with_the_limit_checks_a_first_run_leaves_to_numpy(tmp_path):
    # In fresh processes on an empty numba cache: a short run's checks take numpy (the kernels are
    # not compiled), until the warm-up's _compile_checks has put them in the cache.
    probe = textwrap.dedent("""
        from stewart.physics import mechanical_limits as ml
        from stewart.physics.platform_model import load_platform
        p = load_platform()
        ml.angles_and_distances(ml.JointGeometry.from_platform(p), p.home_position[None], p.home_quaternion[None])
        print(len(ml._angle_rows.signatures), len(ml._pair_distances.signatures))
    """)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"))

    def run(code):
        return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                              env=env).stdout.split()

    assert run(probe) == ["0", "0"]  # cold: numpy, nothing compiled
    run("from stewart.scenario.warmup import _compile_checks; _compile_checks()")
    assert run(probe) == ["1", "1"]  # loaded from the cache the warm-up filled
