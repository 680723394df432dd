"""Writing a report's figures: which pages, rendered in worker processes, with progress and a prompt stop.

Pages: per run its overview (`figures/<run>__overview.png`, stewart.output.overview), with several
runs the comparison page first (`figures/comparison_overview.png`); with detail=True also every
run's per-leg figures and the comparison's (stewart.output.figures).

Where processes can be forked (Linux), up to `workers` child processes render the pages while the
caller writes the rest of the report (timeseries.npz, report.json); a child inherits the recorded
runs without copying them. Each PNG is written under a temporary name and renamed, so a figure is
complete or absent. `Figures.wait(progress, should_stop)` reports every page written, and when
should_stop() turns true it ends the children (within ~0.1 s) and returns the pages already
written. Where forking is not available the pages are rendered in this process, one at a time,
with should_stop checked between pages (a page takes ~0.2-0.5 s).

Importing matplotlib costs a child ~0.7-1 s, more than rendering an overview page; `prewarm()`
(called by `stewart run` before it simulates) forks the workers at once, so that they import
matplotlib and load its fonts on the other core while the run simulates, then wait for their
pages. They receive the runs through their pipe (pickled), so `Figures` takes them only up to
PREWARMED_PAYLOAD_LIMIT_BYTES of recorded arrays and otherwise forks as above; prewarmed workers
not taken end at `release_prewarmed()` or with this process.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import traceback
from multiprocessing.connection import wait as wait_for
from pathlib import Path

import numpy as np

from stewart.output.figures import comparison_detail_figures, run_detail_figures
from stewart.output.overview import comparison_page, run_page

__all__ = ["FIGURES_DIR", "Figures", "figure_jobs", "prewarm", "release_prewarmed", "write_figures"]

FIGURES_DIR = "figures"
# PNG at 90 dpi; zlib level 1: the encoder took ~30 % of a page's time at the default level 6, for
# files ~1.3x smaller.
_SAVE = {"dpi": 90, "format": "png", "pil_kwargs": {"compress_level": 1}}
_POLL_S = 0.1  # [s] how often the parent looks at should_stop while children render
# [bytes] of recorded arrays above which a prewarmed worker is not given the runs: pickling them
# then costs more than the import it saves (measured: a 10 s run, 37 MB, figures 0.5 s sooner; a
# 40 s run, 150 MB, 1 s later, where a worker forked at write time renders while the parent writes
# timeseries.npz; a 4-run compare, 150 MB to each of two workers, 1.5 s later), and the child would
# hold a copy.
PREWARMED_PAYLOAD_LIMIT_BYTES = 64 * 2**20
_PREWARMED: list = []  # [(process, duplex connection)] started by prewarm(), waiting for their pages


def _safe(name: str) -> str:
    return name.replace("/", "_")


def figure_jobs(runs, *, detail: bool = False) -> list[tuple[str, str, int]]:
    """[(report key, kind, run index)] in the order the report lists them."""
    jobs = [("comparison", "comparison", -1)] if len(runs) > 1 else []
    jobs += [(rec.name, "run", i) for i, rec in enumerate(runs)]
    if detail:
        jobs += [(rec.name, "run_detail", i) for i, rec in enumerate(runs)]
        if len(runs) > 1:
            jobs.append(("comparison", "comparison_detail", -1))
    return jobs


def _pages(runs, job, band_m: float, t_start: float) -> dict[str, object]:
    """{file stem: Figure or None} of one job."""
    _, kind, i = job
    if kind == "comparison":
        return {"comparison_overview": comparison_page(runs, band_m=band_m, t_start=t_start)}
    if kind == "run":
        return {f"{_safe(runs[i].name)}__overview": run_page(runs[i], band_m=band_m, t_start=t_start)}
    if kind == "run_detail":
        stem = _safe(runs[i].name)
        return {f"{stem}__{k}": f for k, f in run_detail_figures(runs[i], band_m=band_m, t_start=t_start).items()}
    return comparison_detail_figures(runs, band_m)


def _render(folder: Path, runs, job, band_m: float, t_start: float) -> list[str]:
    """Render one job's pages into folder/figures; their relative paths."""
    written = []
    for stem, fig in _pages(runs, job, band_m, t_start).items():
        if fig is None:
            continue
        rel = f"{FIGURES_DIR}/{stem}.png"
        tmp = folder / FIGURES_DIR / f".{stem}.png.part"
        fig.savefig(tmp, **_SAVE)
        os.replace(tmp, folder / rel)
        written.append(rel)
    return written


def _child(conn, folder, runs, jobs, band_m, t_start) -> None:
    # Ctrl-C reaches the whole process group: the parent decides (and ends this child).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    index = None
    try:
        for index, job in jobs:
            conn.send(("done", index, _render(folder, runs, job, band_m, t_start)))
    except BaseException:  # reported to the parent, which renders the page itself (and raises there)
        conn.send(("error", index, traceback.format_exc()))
    finally:
        conn.close()


def _warm_child(conn) -> None:
    """A prewarmed worker: matplotlib imported and one tiny page rendered (Agg, fonts, the PNG
    encoder loaded), then its share of the pages as `_child`, or nothing when told None / at EOF."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # Ended while importing (the run failed, the process exits): unwind, so that matplotlib's
    # font-cache lock file, if it is writing one, is removed.
    signal.signal(signal.SIGTERM, _exit_now)
    try:
        import io

        from matplotlib.figure import Figure

        fig = Figure(figsize=(1.0, 1.0))
        ax = fig.add_subplot()
        ax.plot([0.0, 1.0], [0.0, 1.0])
        ax.set_title("0")
        fig.savefig(io.BytesIO(), **_SAVE)
    except Exception:  # a failure here shows again, reported, when the page renders
        pass
    try:
        job = conn.recv()
    except (EOFError, OSError):
        return
    if job is None:
        conn.close()
        return
    _child(conn, *job)


def _exit_now(signum, frame) -> None:
    raise SystemExit(0)


def prewarm(workers: int = 1) -> None:
    """Fork `workers` figure workers now (where fork exists), to import matplotlib while the caller
    simulates; the next `Figures` takes them. Nothing if some are already waiting."""
    ctx = _fork_context()
    if ctx is None or _PREWARMED:
        return
    for _ in range(max(0, min(workers, default_workers()))):
        parent_end, child_end = ctx.Pipe(duplex=True)
        proc = ctx.Process(target=_warm_child, args=(child_end,), daemon=True)
        proc.start()
        child_end.close()
        _PREWARMED.append((proc, parent_end))


def release_prewarmed() -> None:
    """Tell the prewarmed workers no `Figures` took to end (each does once its import is done;
    the caller does not wait; at exit multiprocessing ends the daemonic ones still importing)."""
    while _PREWARMED:
        _, conn = _PREWARMED.pop()
        try:
            conn.send(None)
        except OSError:
            pass
        conn.close()


def _payload_bytes(runs) -> int:
    """[bytes] of the arrays the runs' results hold (what a prewarmed worker would be sent)."""
    total = 0
    for rec in runs:
        for value in vars(rec.result).values():
            if isinstance(value, np.ndarray):
                total += value.nbytes
            elif isinstance(value, dict):
                total += sum(v.nbytes for v in value.values() if isinstance(v, np.ndarray))
    return total


def _take_prewarmed(n: int, runs) -> list:
    """Up to n prewarmed workers for these runs ([] when none waits or the runs are too large);
    the others are released."""
    taken = []
    if _PREWARMED and _payload_bytes(runs) <= PREWARMED_PAYLOAD_LIMIT_BYTES:
        while _PREWARMED and len(taken) < n:
            proc, conn = _PREWARMED.pop()
            if proc.is_alive():
                taken.append((proc, conn))
            else:
                conn.close()
    release_prewarmed()
    return taken


def _fork_context():
    try:
        return multiprocessing.get_context("fork")
    except ValueError:  # Windows
        return None


def default_workers() -> int:
    """Worker processes for the figures: the cores this process may use, at most 2 (a page takes
    ~0.3 s: more processes would spend more on starting than they save)."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:
        cores = os.cpu_count() or 1
    return max(1, min(2, cores))


class Figures:
    """A report's figures being written into folder/figures (started on construction)."""

    def __init__(self, folder: Path, runs, *, band_m: float, t_start: float, detail: bool = False,
                 workers: int | None = None):
        self.folder, self.runs, self.band_m, self.t_start = Path(folder), list(runs), band_m, t_start
        self.jobs = figure_jobs(self.runs, detail=detail)
        self.done: dict[int, list[str]] = {}
        self.complete = True
        self._children = []
        (self.folder / FIGURES_DIR).mkdir(exist_ok=True)
        self._before = set((self.folder / FIGURES_DIR).glob("*.png"))
        workers = default_workers() if workers is None else workers
        ctx = _fork_context() if workers > 0 and self.jobs else None
        if ctx is None:
            return
        shares = [list(enumerate(self.jobs))[w::workers] for w in range(min(workers, len(self.jobs)))]
        warm = _take_prewarmed(len(shares), self.runs)
        for share in shares:
            if warm:  # matplotlib already imported there
                proc, conn = warm.pop()
                try:
                    conn.send((self.folder, self.runs, share, band_m, t_start))
                    self._children.append((proc, conn))
                    continue
                except (OSError, ValueError):  # it ended meanwhile: fork one as below
                    conn.close()
            parent_end, child_end = ctx.Pipe(duplex=False)
            proc = ctx.Process(target=_child, args=(child_end, self.folder, self.runs, share, band_m, t_start),
                               daemon=True)
            proc.start()
            child_end.close()
            self._children.append((proc, parent_end))

    def _stop_children(self) -> None:
        for proc, conn in self._children:
            if proc.is_alive():
                proc.terminate()
            proc.join(timeout=2.0)
            self._drain(conn)  # pages a child finished while the parent was deciding to stop
            conn.close()
        self._children = []
        for part in (self.folder / FIGURES_DIR).glob(".*.png.part"):
            part.unlink(missing_ok=True)

    def _drain(self, conn) -> None:
        try:
            while conn.poll():
                kind, index, payload = conn.recv()
                if kind == "done":
                    self.done[index] = payload
        except (EOFError, OSError):
            pass

    def _remove_unlisted(self) -> None:
        """A child ended between writing a page and reporting it leaves a page no report lists:
        removed, so that the folder holds exactly what report.json names."""
        listed = {self.folder / rel for rels in self.done.values() for rel in rels}
        for page in set((self.folder / FIGURES_DIR).glob("*.png")) - self._before - listed:
            page.unlink(missing_ok=True)

    def wait(self, progress=None, should_stop=None) -> dict[str, list[str]]:
        """Wait for the pages (rendering here what no child did); {report key: [relative paths]}.
        progress(done, total) after each page; should_stop() ends the rendering early, with
        `complete` False."""
        total = len(self.jobs)
        open_conns = {conn: proc for proc, conn in self._children}
        try:
            while open_conns:
                if should_stop is not None and should_stop():
                    self.complete = False
                    break
                for conn in wait_for(list(open_conns), timeout=_POLL_S):
                    try:
                        kind, index, payload = conn.recv()
                    except EOFError:
                        open_conns.pop(conn)
                        continue
                    if kind == "done":
                        self.done[index] = payload
                        if progress is not None:
                            progress(len(self.done), total)
        finally:
            self._stop_children()
        for index, job in enumerate(self.jobs):  # in this process: no fork, or a child failed
            if not self.complete or index in self.done:
                continue
            if should_stop is not None and should_stop():
                self.complete = False
                break
            self.done[index] = _render(self.folder, self.runs, job, self.band_m, self.t_start)
            if progress is not None:
                progress(len(self.done), total)
        if not self.complete:
            self._remove_unlisted()
        out: dict[str, list[str]] = {}
        for index, (key, _, _) in enumerate(self.jobs):
            out.setdefault(key, []).extend(self.done.get(index, []))
        return {k: v for k, v in out.items() if v}

    def close(self) -> None:
        """End the children (after an error elsewhere in the report)."""
        self._stop_children()


def write_figures(folder: Path, runs, *, band_m: float, t_start: float, detail: bool = False,
                  progress=None, should_stop=None, workers: int | None = None) -> dict[str, list[str]]:
    """Write the figures of `runs` under folder/figures; {run name or "comparison": [paths]}."""
    return Figures(folder, runs, band_m=band_m, t_start=t_start, detail=detail, workers=workers).wait(
        progress, should_stop)
