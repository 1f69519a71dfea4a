#!/usr/bin/env python3
"""`make bench`: run every bench/bench_*.py's ``run()`` and write bench/results.json.

Each module returns a flat dict of named figures ("planner.plan_ms": 12.3, ...).  Figures are
measured side by side in this one run, so ratios between them are meaningful; a module that
fails is reported (``<module>.error``) and the others still run.  Arguments name the modules to
run (``push_map``); ``--name`` options go to each named module's ``run(name=True)``
(``make bench BENCH_ARGS="push_map --quick"``).
"""

from __future__ import annotations

import importlib.util
import inspect
import json
import platform
import sys
import time
import traceback
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
OPT_IN = {"realism", "push_map"}  # long matrices: only when named (`make bench BENCH_ARGS=realism`)


def _load(path: Path) -> Any:
    spec = importlib.util.spec_from_file_location(f"heeltoe_bench_{path.stem[len('bench_'):]}", path)
    assert spec and spec.loader
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def main(argv: list[str]) -> int:
    only = {a for a in argv[1:] if not a.startswith("--")}
    # options for the named modules: `--quick` -> run(quick=True) for each module whose run() takes it
    flags = {a[2:].replace("-", "_"): True for a in argv[1:] if a.startswith("--")}
    results: dict[str, object] = {}
    failures = 0
    modules: dict[str, Any] = {}
    for path in sorted(HERE.glob("bench_*.py")):
        name = path.stem[len("bench_"):]
        if (only and name not in only) or (not only and name in OPT_IN):
            continue
        print(f"[bench] {name} ...", flush=True)
        t0 = time.perf_counter()
        try:
            mod = _load(path)
            accepted = inspect.signature(mod.run).parameters
            unknown = sorted(f for f in flags if f not in accepted)
            if unknown:
                raise SystemExit(f"bench {name}: run() takes no option --{', --'.join(unknown)}")
            figures = mod.run(**flags)
            modules[name] = mod
            for k, v in figures.items():
                results[k] = v
                print(f"  {k} = {v}")
        except Exception:  # noqa: BLE001 - one failing benchmark must not hide the others
            failures += 1
            results[f"{name}.error"] = traceback.format_exc(limit=3).strip().splitlines()[-1]
            traceback.print_exc()
        results[f"{name}.bench_wall_s"] = round(time.perf_counter() - t0, 3)
    # derived figures (e.g. the walk's per-tick time budget) from this run's and the stored ones
    out = HERE / "results.json"
    stored: dict[str, object] = json.loads(out.read_text()) if out.exists() else {}
    for path in sorted(HERE.glob("bench_*.py")):
        mod = modules.get(path.stem[len("bench_"):]) or _load(path)
        derive = getattr(mod, "derive", None)
        if derive is not None:
            try:
                derived = derive({**stored, **results})
            except Exception:  # noqa: BLE001 - a missing figure must not lose the measured ones
                traceback.print_exc()
                continue
            for k, v in derived.items():
                results[k] = v
                print(f"  {k} = {v}")
    results["meta.python"] = platform.python_version()
    results["meta.machine"] = f"{platform.machine()} {platform.processor() or ''}".strip()
    results["meta.timestamp"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    existing: dict[str, object] = {}
    if only and out.exists():
        existing = json.loads(out.read_text())
    existing.update(results)
    out.write_text(json.dumps(existing, indent=2, sort_keys=True) + "\n")
    print(f"[bench] wrote {out} ({len(results)} figures, {failures} failed modules)")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
