"""Every float series of a few plants under both loops, saved to compare two versions bit for bit.

    python benchmarks/series_against.py OUT.npz                        # this checkout
    PYTHONPATH=OTHER_SOURCE python benchmarks/series_against.py OTHER.npz   # another version
    python benchmarks/series_against.py --compare OUT.npz OTHER.npz

For a change meant to keep the arithmetic (e.g. a kernel split into two calls): heave_sine (no
supply), limited_pump (a supply), limited_pump with hoses, supply_drop, model_mismatch, 2 s each,
under the readable and the compiled loop; `--compare` says which arrays differ (exact equality,
NaN equal to NaN: the two files come from the same machine and numba target).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

import numpy as np

CASES = (("heave_sine", {}), ("limited_pump", {}), ("limited_pump", {"hose.length_m": 1.0}),
         ("supply_drop", {}), ("model_mismatch", {}))


def dump(path: str) -> None:
    import stewart
    from stewart.scenario import runner

    out = {}
    for name, settings in CASES:
        scenario = stewart.load_scenario(name)
        if settings:
            scenario = scenario.with_settings(settings)
        scenario = scenario.with_overrides(duration_s=2.0, seed=None)
        for loop in ("reference", "fast"):
            plan = runner.prepare(scenario, [scenario.controller.name])
            result = runner.run_prepared(plan, [scenario.controller.name], loop=loop).runs[0].result
            for f in dataclasses.fields(result):
                value = getattr(result, f.name)
                if isinstance(value, np.ndarray) and value.dtype.kind == "f":
                    out[f"{name}{'+'.join(settings)}/{loop}/{f.name}"] = value
    np.savez(path, **out)
    print(f"{len(out)} arrays in {path}")


def compare(a_path: str, b_path: str) -> int:
    with np.load(a_path) as a, np.load(b_path) as b:
        if sorted(a.files) != sorted(b.files):
            print(f"different arrays: {sorted(set(a.files) ^ set(b.files))}")
            return 1
        bad = [k for k in a.files if a[k].shape != b[k].shape or not np.array_equal(a[k], b[k], equal_nan=True)]
        print(f"{len(a.files)} arrays; {len(bad)} differ{': ' + ', '.join(bad) if bad else ''}")
        return 1 if bad else 0


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("out", nargs="?")
    p.add_argument("--compare", nargs=2, metavar=("A", "B"))
    args = p.parse_args()
    if args.compare:
        return compare(*args.compare)
    if not args.out:
        p.error("give OUT.npz, or --compare A B")
    dump(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
