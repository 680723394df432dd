"""timeseries.npz written while the run is simulated: a long run's ~100 MB go to the file on the
second core, so the run ends without paying for them (BENCHMARKS.md "What a user waits for").

The simulation records into preallocated arrays, one row per control step (stewart.sim.recorder).
`SeriesStream.begin(result)` gets a SimulationResult whose arrays are those buffers, lays out one
uncompressed member per array in a file (numpy's .npz layout: a zip of .npy files, the same keys as
`SimulationResult.npz_arrays`), and a thread copies each block of finished rows to its member
(`rows_done(stop)`, called by the loop after each compiled segment: os.pwrite and zlib.crc32 run
without the GIL, the segment too). `take(arrays, path)` completes the file (the rows not yet
written, the CRCs, the arrays that are not row buffers, e.g. meta_json, and the central directory,
by zipfile) and moves it to `path`, but only when every streamed member is exactly one of `arrays`
(the same buffer, shape and dtype): a run that failed or was interrupted (fewer rows), or any
other difference, gets False, and the caller writes the file from memory as before
(stewart.output.npz.write_npz). The file is the one write_npz writes: `numpy.load` reads it, the
same keys and bytes (tests/test_npz_stream.py).

The file lives in a temporary sibling of the report folder (`.NAME.stream-PID-*`, removed by
`discard()`, or by stewart.output.folders.clean_stale after a killed command), so that the move into
the report's temporary folder is a rename on one file system.
"""

from __future__ import annotations

import io
import os
import queue
import shutil
import threading
import zipfile
import zlib
from pathlib import Path

import numpy as np
from numpy.lib import format as npy_format

from stewart.output.folders import temp_name
from stewart.output.npz import write_members

__all__ = ["SeriesStream"]


def _npy_header(a: np.ndarray) -> bytes:
    buf = io.BytesIO()
    npy_format.write_array_header_1_0(buf, npy_format.header_data_from_array_1_0(a))
    return buf.getvalue()


def _row_buffer(a, n_rows: int) -> bool:
    """Whether `a` is a recorder-like buffer: n_rows rows, C order, plain numbers."""
    return (isinstance(a, np.ndarray) and a.ndim >= 1 and a.shape[0] == n_rows and a.flags.c_contiguous
            and not a.dtype.hasobject and a.dtype.kind in "biufc")


class _Member:
    """One streamed .npy member: its array, zip entry and where its data start in the file."""

    def __init__(self, key: str, array: np.ndarray, offset: int):
        self.key, self.array = key, array
        self.info = zipfile.ZipInfo(f"{key}.npy")  # 1980-01-01 00:00, as zipfile.open(name, "w")
        self.info.compress_type = zipfile.ZIP_STORED
        self.info.external_attr = 0o600 << 16
        self.info.header_offset = offset
        self.info.CRC = 0  # until take()
        self.npy = _npy_header(array)
        self.info.file_size = self.info.compress_size = len(self.npy) + array.nbytes
        self.local = self.info.FileHeader(zip64=True)  # same length once the CRC is known
        self.data_offset = offset + len(self.local) + len(self.npy)
        self.row_bytes = array.nbytes // max(array.shape[0], 1)
        self.crc = zlib.crc32(self.npy)
        self.end = self.data_offset + array.nbytes


class SeriesStream:
    """A run's timeseries.npz, written while it runs (see the module docstring).

    folder: an existing folder beside the report folder (`for_report`), or any folder of one's own."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.path = self.folder / "timeseries.npz"
        self._members: list[_Member] = []
        self._fd: int | None = None
        self._written = 0  # rows [0, written) are in the file
        self._n_rows = 0
        self._queue: queue.SimpleQueue | None = None
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None
        self.taken = False  # take() moved the completed file to its place

    @classmethod
    def for_report(cls, out: str | os.PathLike) -> SeriesStream | None:
        """A stream in a new temporary sibling of report folder `out`; None when its parent does
        not exist yet or takes no new folder (the report is then written from memory as before)."""
        out = Path(os.path.abspath(out))
        try:
            folder = out.parent / temp_name(out.name, "stream")
            folder.mkdir()
        except OSError:
            return None
        return cls(folder)

    # ------------------------------------------------------------------ the run's side
    def begin(self, result) -> None:
        """Lay out the file for `result`'s row buffers (filled as the run goes) and start the
        writer thread. A failure here (e.g. a full disk) leaves the stream unused, not the run."""
        try:
            self._n_rows = n_rows = len(result.t)
            offset = 0
            for key, a in result.npz_arrays().items():
                if _row_buffer(a, n_rows):
                    m = _Member(key, a, offset)
                    self._members.append(m)
                    offset = m.end
            self._fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o644)
            os.ftruncate(self._fd, offset)  # the data areas: filled by rows_done
            for m in self._members:
                os.pwrite(self._fd, m.local + m.npy, m.info.header_offset)
        except OSError as exc:
            self._error = exc
            return
        self._queue = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._drain, name="stewart-series-stream", daemon=True)
        self._thread.start()

    def rows_done(self, stop: int) -> None:
        """Rows [0, stop) of every buffer are final: queue them for the file."""
        if self._queue is not None:
            self._queue.put(int(stop))

    def _drain(self) -> None:
        while True:
            stop = self._queue.get()
            if stop is None:
                return
            if self._error is None:
                try:
                    self._write_rows(min(stop, self._n_rows))
                except BaseException as exc:  # kept for take(), which then falls back
                    self._error = exc

    def _write_rows(self, stop: int) -> None:
        start = self._written
        if stop <= start:
            return
        for m in self._members:
            block = memoryview(m.array[start:stop]).cast("B")
            os.pwrite(self._fd, block, m.data_offset + start * m.row_bytes)
            m.crc = zlib.crc32(block, m.crc)
        self._written = stop

    def _stop_thread(self) -> None:
        if self._thread is not None:
            self._queue.put(None)
            self._thread.join()
            self._thread = None

    # ------------------------------------------------------------------ the report's side
    def take(self, arrays: dict[str, np.ndarray], path: str | os.PathLike) -> bool:
        """Complete the file with `arrays` (the report's, keys as write_npz's) and move it to
        `path`; False (nothing moved) unless every streamed member is one of `arrays` unchanged."""
        self._stop_thread()
        if self.taken or self._fd is None or self._error is not None or not self._matches(arrays):
            return False
        try:
            self._write_rows(self._n_rows)
            for m in self._members:
                m.info.CRC = m.crc
                os.pwrite(self._fd, m.info.FileHeader(zip64=True), m.info.header_offset)
            streamed = {m.key for m in self._members}
            with open(self._fd, "r+b", closefd=False) as fh:
                fh.seek(self._members[-1].end if self._members else 0)
                with zipfile.ZipFile(fh, "w", compression=zipfile.ZIP_STORED, allowZip64=True) as zf:
                    for m in self._members:  # the central directory lists them too
                        zf.filelist.append(m.info)
                        zf.NameToInfo[m.info.filename] = m.info
                    write_members(zf, {k: v for k, v in arrays.items() if k not in streamed})
            os.close(self._fd)
            self._fd = None
            os.replace(self.path, path)
        except (OSError, ValueError, zipfile.LargeZipFile):  # e.g. a full disk: written from memory
            return False
        self.taken = True
        return True

    def _matches(self, arrays: dict[str, np.ndarray]) -> bool:
        for m in self._members:
            a = arrays.get(m.key)
            if not (isinstance(a, np.ndarray) and a.shape == m.array.shape and a.dtype == m.array.dtype
                    and a.ctypes.data == m.array.ctypes.data and a.flags.c_contiguous):
                return False
        return True

    def discard(self) -> None:
        """Stop the writer and remove the temporary folder (the file too, unless taken)."""
        self._stop_thread()
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
        shutil.rmtree(self.folder, ignore_errors=True)
