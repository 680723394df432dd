"""The README's main comparison: every controller with its defaults and with gains tuned over
plants, side by side on the same drawn plants, as statistics (docs/sweeps.md "The main comparison").

    python scripts/comparison_statistics.py --out runs/comparison [--draws 100] [--workers N]
        [--motions six_dof_sine,fast_roll_heave] [--duration S] [--jobs 2] [tuning budget options]

1. For each controller: `stewart tune six_dof_sine heave_chirp --controller NAME --plants
   comparison_train --draws TRAIN --test fast_roll_heave --seeds SEEDS --duration TUNE_S` into
   OUT/tuned/NAME (skipped when OUT/tuned/NAME/tune.json exists: the script resumes); --jobs
   controllers are tuned at once, each in its own process.
2. For each motion (the bundled `comparison` sweep's four, or --motions) in turn:
   OUT/comparison_tuned-MOTION.toml, the bundled sweep on that motion with each controller twice,
   its defaults and `NAME@tuned/NAME/sweep_params.toml` (the same plants: a paired comparison), and
   `stewart sweep OUT/comparison_tuned-MOTION.toml --out OUT/sweep-MOTION --draws DRAWS [--duration S]`
   (resumes). One sweep per motion, so that a run stopped after some motions keeps their table.
3. After each motion, OUT/table.md (and stdout at the end): per motion and controller, the
   worst-leg RMS median and p95 with bootstrap 95 % intervals, default | tuned, the failure and
   saturation rates, the tuned-beats-default paired win rate, the command and the wall times
   (OUT/wall.json keeps them over resumed invocations).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

CONTROLLERS = ("afsmc", "pff", "pid", "smc", "cascade", "arc")
TRAIN = ("six_dof_sine", "heave_chirp")
TEST = ("fast_roll_heave",)
COMPARISON_MOTIONS = ("six_dof_sine", "fast_roll_heave", "heave_chirp", "flight_manoeuvre")  # sweeps/comparison.toml


def _cli(argv: list[str]) -> int:
    from stewart import cli

    print("$ stewart " + " ".join(argv), file=sys.stderr, flush=True)
    return cli.main(argv)


def _tune_one(name: str, out: Path, args) -> int:
    folder = out / "tuned" / name
    argv = ["tune", *TRAIN, "--controller", name, "--plants", "comparison_train", "--draws", str(args.train_draws),
            "--test-draws", str(args.train_draws), "--seeds", str(args.seeds), "--trials-per-gain",
            str(args.trials_per_gain), "--duration", str(args.tune_duration), "--out", str(folder), "--quiet"]
    for t in TEST:
        argv += ["--test", t]
    return _cli(argv)


def tune_all(out: Path, args) -> None:
    todo = [n for n in args.controllers if not (out / "tuned" / n / "tune.json").is_file()]
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        codes = dict(zip(todo, pool.map(_tune_one, todo, [out] * len(todo), [args] * len(todo))))
    bad = {n: c for n, c in codes.items() if c != 0}
    if bad:
        raise SystemExit(f"stewart tune exited {bad}")


def sweep_file(out: Path, controllers, motions: list[str], tuned: bool) -> Path:
    """The bundled comparison sweep with the tuned gains beside the defaults and/or other motions."""
    from stewart.assets import sweeps_dir

    text = (sweeps_dir() / "comparison.toml").read_text()
    labels = []
    for name in controllers:
        labels += [f'"{name}"'] + ([f'"{name}@tuned/{name}/sweep_params.toml"'] if tuned else [])
    text, n = re.subn(r"^controllers = \[.*\]$", f"controllers = [{', '.join(labels)}]", text, flags=re.M)
    assert n == 1, "the bundled comparison sweep has one controllers line"
    text, n = re.subn(r"^scenarios = \[.*\]$", "scenarios = [" + ", ".join(f'"{m}"' for m in motions) + "]",
                      text, flags=re.M)
    assert n == 1, "the bundled comparison sweep has one scenarios line"
    name = "comparison_tuned-" + "-".join(motions)
    text = re.sub(r'^name = ".*"$', f'name = "{name}"', text, flags=re.M)
    path = out / f"{name}.toml"
    path.write_text(text)
    return path


def _ci(s: dict, key: str) -> str:
    v, ci = s.get(key), s.get(f"{key}_ci")
    if v is None:
        return "n/a"
    return f"{1e3 * v:.3g} [{1e3 * ci[0]:.3g}, {1e3 * ci[1]:.3g}]" if ci else f"{1e3 * v:.3g}"


def _pct(p: dict | None) -> str:
    if not p or p.get("rate") is None:
        return "n/a"
    return f"{100 * p['rate']:.0f} % [{100 * p['ci'][0]:.0f}, {100 * p['ci'][1]:.0f}]"


def _tuned_battery(out: Path, name: str) -> str:
    """Whether the tuned gains passed the full battery (tune.json), with the failed checks."""
    path = out / "tuned" / name / "tune.json"
    if not path.is_file():
        return "n/a"
    fb = json.loads(path.read_text())["constraints"].get("tuned_full_battery")
    if not isinstance(fb, dict):
        return "n/a"
    failed = [c["name"] for c in fb.get("checks", []) if not c["passed"]]
    return "yes" if not failed else "no: " + ", ".join(failed)


def table(summaries: list[dict], controllers=CONTROLLERS, out: Path | None = None) -> str:
    metric = summaries[0]["error_metric"]
    lines = [f"Worst-leg RMS [mm] over {summaries[0]['draws']} drawn plants per motion (median, p95 and max with "
             "bootstrap 95 % intervals; failure and saturation > 1 % shares and the paired win rates with Wilson 95 % "
             f"intervals). Error metric `{metric}`; default | tuned over plants (comparison_train, other plants).", "",
             "| motion | controller | median default | median tuned | p95 default | p95 tuned | max default | max tuned | "
             "failed default / tuned | saturated > 1 % default / tuned | tuned beats default | tuned passes the full "
             "battery |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    entries = [(k, v) for summary in summaries for k, v in summary["scenarios"].items()]
    for sc, entry in entries:
        ctrl = entry["controllers"]
        for name in controllers:
            tuned = f"{name}@tuned/{name}/sweep_params.toml"
            d, t = ctrl.get(name), ctrl.get(tuned)
            if d is None:
                continue
            t = t or {"metrics": {metric: {}}}  # --skip-tuning: the defaults alone
            md, mt = d["metrics"][metric], t["metrics"][metric]
            win = entry["win_rate"].get(tuned, {}).get(name)
            battery = _tuned_battery(out, name) if out is not None and tuned in ctrl else "n/a"
            lines.append(f"| {sc} | {name} | {_ci(md, 'median')} | {_ci(mt, 'median')} | {_ci(md, 'p95')} | "
                         f"{_ci(mt, 'p95')} | {_ci(md, 'max')} | {_ci(mt, 'max')} | "
                         f"{_pct(d.get('failure'))} / {_pct(t.get('failure'))} | "
                         f"{_pct(d.get('saturated_over_limit'))} / {_pct(t.get('saturated_over_limit'))} | {_pct(win)} | "
                         f"{battery} |")
    for sc, entry in entries:  # who beats whom on the same plant: row beats column
        for label, suffix in (("defaults", ""), ("tuned", "@tuned/{n}/sweep_params.toml")):
            keys = [(n, n + suffix.format(n=n)) for n in controllers]
            keys = [(n, k) for n, k in keys if k in entry["controllers"]]
            if len(keys) < 2:
                continue
            lines += ["", f"{sc}, {label}: share of the plants on which the row's worst-leg RMS is below the column's "
                      "(Wilson 95 %)", "", "| beats | " + " | ".join(n for n, _ in keys) + " |",
                      "|---" * (len(keys) + 1) + "|"]
            for n, k in keys:
                lines.append(f"| {n} | " + " | ".join("-" if k == k2 else _pct(entry["win_rate"].get(k, {}).get(k2))
                                                       for _, k2 in keys) + " |")
    return "\n".join(lines) + "\n"


def _footer(wall: dict) -> str:
    tuning = f"tuning {wall['tuning_s'] / 60:.1f} min, " if "tuning_s" in wall else ""
    return (f"\nCommand: {wall.get('command', 'n/a')}\n"
            f"Wall time: {tuning}sweeps " + ", ".join(f"{m} {v / 60:.1f} min" for m, v in wall["sweep_s"].items())
            + f" ({time.strftime('%Y-%m-%d', time.gmtime())}).\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, help="folder (created; an interrupted run resumes)")
    ap.add_argument("--draws", type=int, default=100, help="comparison plants per motion (default 100)")
    ap.add_argument("--train-draws", type=int, default=8, help="training (and test) plants per motion (default 8)")
    ap.add_argument("--seeds", type=int, default=3, help="tuner seeds (default 3)")
    ap.add_argument("--trials-per-gain", type=int, default=10, help="tuning budget per gain and seed (default 10)")
    ap.add_argument("--tune-duration", type=float, default=6.0, help="tuning runs' length [s] (default 6)")
    ap.add_argument("--workers", type=int, help="sweep workers (default: one per core)")
    ap.add_argument("--jobs", type=int, default=1, help="controllers tuned at once, one process each (default 1)")
    ap.add_argument("--motions", help="comma list of the comparison's motions (default: the bundled sweep's four)")
    ap.add_argument("--duration", type=float, help="comparison runs' length [s] (default: each motion's own)")
    ap.add_argument("--skip-tuning", action="store_true", help="only the defaults (no tuned column)")
    ap.add_argument("--controllers", default=",".join(CONTROLLERS), help="comma list (default: all six)")
    ap.add_argument("--table-only", action="store_true",
                    help="only rewrite OUT/table.md from the finished motions' summaries (no tuning, no sweep)")
    args = ap.parse_args()
    args.controllers = args.controllers.split(",")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    wall_path = out / "wall.json"  # wall time of each step, kept over resumed invocations
    wall = json.loads(wall_path.read_text()) if wall_path.is_file() else {"sweep_s": {}}
    started = time.time()
    if args.table_only:
        motions = args.motions.split(",") if args.motions else list(COMPARISON_MOTIONS)
        done = [out / f"sweep-{m}" / "summary.json" for m in motions]
        summaries = [json.loads(p.read_text()) for p in done if p.is_file()]
        (out / "table.md").write_text(table(summaries, args.controllers, out) + _footer(wall))
        return
    if not args.skip_tuning and not all((out / "tuned" / n / "tune.json").is_file() for n in args.controllers):
        tune_all(out, args)
        wall["tuning_s"] = wall.get("tuning_s", 0.0) + time.time() - started
        wall_path.write_text(json.dumps(wall, indent=1))
    # One sweep per motion (OUT/sweep-MOTION): each finished motion is in table.md even when a later
    # one is stopped; the same plants (draws 0..DRAWS-1 of the sweep's seed) for every motion.
    motions = args.motions.split(",") if args.motions else list(COMPARISON_MOTIONS)
    summaries = []
    for motion in motions:
        path = sweep_file(out, args.controllers, [motion], tuned=not args.skip_tuning)
        folder = out / f"sweep-{motion}"
        argv = ["sweep", str(path), "--out", str(folder), "--draws", str(args.draws), "--quiet"]
        if folder.exists():
            argv.append("--resume")
        if args.workers:
            argv += ["--workers", str(args.workers)]
        if args.duration:
            argv += ["--duration", str(args.duration)]
        t0 = time.time()
        code = _cli(argv)
        if code != 0:
            raise SystemExit(f"stewart sweep exited {code}")
        wall["sweep_s"][motion] = wall["sweep_s"].get(motion, 0.0) + time.time() - t0
        wall["command"] = "python scripts/comparison_statistics.py " + " ".join(sys.argv[1:])
        wall_path.write_text(json.dumps(wall, indent=1))
        summaries.append(json.loads((folder / "summary.json").read_text()))
        text = table(summaries, args.controllers, out) + _footer(wall)
        (out / "table.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
