"""timeseries.npz written at the speed of the disk: numpy's .npz layout (a zip of .npy files, read
by `numpy.load`), stored without compression and written straight from the arrays' memory.

`numpy.savez_compressed` spends ~95 % of a long run's writing in zlib (3.7 s of a 40 s run's
report); `numpy.savez` still copies every array in 16 MB chunks through `tobytes`. Here each .npy
header is numpy's own (`numpy.lib.format`) and the data go from the array's buffer to the file in
one call; zipfile computes the CRC-32 on the way (zlib.crc32, ~3 GB/s). `compress=True` gives the
zlib-deflated file `savez_compressed` writes (smaller: ~0.8 of the size for a run's series).
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
from numpy.lib import format as npy_format

__all__ = ["write_members", "write_npz"]


def _plain(a: np.ndarray) -> bool:
    """Whether a's bytes can go to the file as they are (C order, no objects, a byte buffer)."""
    return a.flags.c_contiguous and not a.dtype.hasobject and a.dtype.kind in "biufc" and a.ndim > 0


def write_npz(path: str | Path, arrays: dict[str, np.ndarray], *, compress: bool = False) -> None:
    """Write {name: array} as `path` (.npz, keys = names, as numpy.savez / savez_compressed)."""
    mode = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
    with zipfile.ZipFile(path, "w", compression=mode, allowZip64=True) as zf:
        write_members(zf, arrays)


def write_members(zf: zipfile.ZipFile, arrays: dict[str, np.ndarray]) -> None:
    """Each {name: array} as member `name.npy` of the open archive zf (its compression)."""
    for key, value in arrays.items():
        a = np.asanyarray(value)
        with zf.open(f"{key}.npy", "w", force_zip64=True) as fh:
            if _plain(a):
                npy_format.write_array_header_1_0(fh, npy_format.header_data_from_array_1_0(a))
                fh.write(memoryview(a).cast("B"))
            else:  # strings (the metadata JSON), Fortran order: numpy's own writer
                npy_format.write_array(fh, a, allow_pickle=False)
