"""timeseries.npz written while the run is simulated (stewart.output.npz_stream): the streamed file is
byte for byte the file write_npz writes of the same arrays (one process), it is used only when it
holds exactly the report's arrays, and no temporary file outlives a command."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile

import numpy as np
import pytest
from conftest import scenario_path

from stewart.output.folders import clean_stale
from stewart.output.npz import write_npz
from stewart.output.npz_stream import SeriesStream
from stewart.scenario.plan import prepare
from stewart.scenario.schema import load_scenario


class _Result:
    """What SeriesStream.begin reads of a SimulationResult: t and npz_arrays()."""

    def __init__(self, arrays):
        self.arrays, self.t = arrays, arrays["t"]

    def npz_arrays(self):
        return self.arrays


def _buffers(n):
    return {"t": np.empty(n), "pos": np.empty((n, 6)), "qpos": np.empty((n, 25)),
            "flags": np.empty((n, 2), dtype=np.int64)}


def _fill_in_blocks(stream, buffers, stops, rng):
    """Fill each block of rows once, then tell the stream (rows once done never change)."""
    done = 0
    for stop in stops:
        for b in buffers.values():
            b[done:stop] = rng.integers(-9, 9, b[done:stop].shape) if b.dtype.kind == "i" \
                else rng.standard_normal(b[done:stop].shape)
        stream.rows_done(stop)
        done = stop


@pytest.mark.parametrize("stops", [(), (1,), (0, 250, 251, 999), (1001,)])
def test_the_streamed_file_is_write_npzs_file_byte_for_byte(tmp_path, stops):
    n = 1001
    buffers = _buffers(n)
    arrays = {**buffers, "meta_json": np.array('{"status": "ok"}'), "small": np.arange(3.0)}
    stream = SeriesStream.for_report(tmp_path / "out")
    assert stream.folder.parent == tmp_path and stream.folder.name.startswith(".out.stream-")
    stream.begin(_Result(arrays))
    rng = np.random.default_rng(7)
    _fill_in_blocks(stream, buffers, stops, rng)
    last = stops[-1] if stops else 0
    for b in buffers.values():  # the rows after the last block: written by take()
        b[last:] = 3
    (tmp_path / "report").mkdir()
    assert stream.take(arrays, tmp_path / "report" / "timeseries.npz")
    stream.discard()
    write_npz(tmp_path / "reference.npz", arrays)
    assert (tmp_path / "report" / "timeseries.npz").read_bytes() == (tmp_path / "reference.npz").read_bytes()
    with zipfile.ZipFile(tmp_path / "report" / "timeseries.npz") as zf:
        assert zf.testzip() is None  # every CRC-32
    with np.load(tmp_path / "report" / "timeseries.npz") as z:
        assert sorted(z.files) == sorted(arrays)
        for key, value in arrays.items():
            np.testing.assert_array_equal(z[key], value)
    assert sorted(os.listdir(tmp_path)) == ["reference.npz", "report"]  # the stream's folder is gone


def test_a_changed_set_of_arrays_is_refused_and_nothing_moved(tmp_path):
    """An interrupted or failed run keeps fewer rows (views of the buffers), another array object,
    a missing key: the stream says False and the caller writes from memory."""
    n = 100
    for change in ("truncated", "copied", "missing"):
        buffers = _buffers(n)
        arrays = {**buffers, "meta_json": np.array("{}")}
        stream = SeriesStream.for_report(tmp_path / change)
        stream.begin(_Result(arrays))
        _fill_in_blocks(stream, buffers, (50,), np.random.default_rng(1))
        final = dict(arrays)
        if change == "truncated":
            final["pos"] = final["pos"][:50]
        elif change == "copied":
            final["pos"] = final["pos"].copy()
        else:
            del final["qpos"]
        target = tmp_path / f"{change}.npz"
        assert not stream.take(final, target)
        assert not target.exists()
        stream.discard()
        assert not stream.folder.exists()


def test_a_stream_that_cannot_lay_out_its_file_is_unused_not_fatal(tmp_path):
    stream = SeriesStream(tmp_path / "missing-folder")  # os.open fails in begin
    buffers = _buffers(10)
    stream.begin(_Result(buffers))
    stream.rows_done(10)
    assert not stream.take(buffers, tmp_path / "x.npz")
    stream.discard()
    assert SeriesStream.for_report(tmp_path / "no" / "such" / "out") is None  # no parent: no stream


def test_a_stale_stream_folder_of_a_killed_command_is_removed(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f".r.stream-{dead.pid}-0123abcd"
    stale.mkdir()
    (stale / "timeseries.npz").write_bytes(b"x")
    alive = tmp_path / f".r.stream-{os.getpid()}-0123abcd"
    alive.mkdir()
    clean_stale(tmp_path)
    assert sorted(os.listdir(tmp_path)) == [alive.name]


@pytest.mark.parametrize("loop", ["fast", "reference"])
def test_a_run_streams_its_recorder_rows(tmp_path, loop):
    """simulate(..., series_sink=): the compiled loop reports its segments' rows (the reference loop
    none: take() writes them); the file is the one write_npz writes of the result."""
    plan = prepare(load_scenario(scenario_path("heave_sine")).with_overrides(duration_s=0.3), ["pid"])
    stream = SeriesStream.for_report(tmp_path / "out")
    seen = []
    rows_done = stream.rows_done
    stream.rows_done = lambda stop: seen.append(stop) or rows_done(stop)
    result = plan.simulate(plan.controller("pid"), loop=loop, series_sink=stream,
                           should_stop=lambda: False)
    arrays = result.npz_arrays()
    assert stream.take(arrays, tmp_path / "timeseries.npz")
    stream.discard()
    n = len(result.t)
    if loop == "fast":
        assert len(seen) > 10 and seen == sorted(seen) and seen[-1] == n
    else:
        assert seen == []
    write_npz(tmp_path / "reference.npz", arrays)
    assert (tmp_path / "timeseries.npz").read_bytes() == (tmp_path / "reference.npz").read_bytes()


@pytest.mark.parametrize("extra, taken", [((), [True]), (("--compress",), [])])
def test_stewart_run_takes_the_streamed_file(tmp_path, capsys, monkeypatch, extra, taken):
    """The CLI's own path: the streamed file becomes the report's timeseries.npz (not a silent
    fallback to writing from memory), and nothing but the report is left beside it."""
    from stewart import cli

    seen = []
    take = SeriesStream.take
    monkeypatch.setattr(SeriesStream, "take", lambda self, *a: seen.append(take(self, *a)) or seen[-1])
    code = cli.main(["run", "heave_sine", "--no-figures", "--duration", "0.2", "--quiet",
                     "--out", str(tmp_path / "r"), *extra])
    capsys.readouterr()
    assert code == 0
    assert seen == taken
    assert os.listdir(tmp_path) == ["r"]
    with np.load(tmp_path / "r" / "timeseries.npz") as z:
        assert z["pos"].shape == (len(z["t"]), 6) and np.isfinite(z["pos"]).all()
