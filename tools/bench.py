"""`make bench`: run every tools/bench_*.py and merge their results into out/bench.json.

Each bench module has ``run() -> dict`` returning ``{top_level_key: {...}}``.
Speed targets are checked here, as ratios or numbers measured in this one run,
never by timed unit tests. Exit code 1 if a module fails (its error is recorded).

    python tools/bench.py [--only NAME ...] [--out out/bench.json]
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import time
import traceback
from pathlib import Path

TOOLS = Path(__file__).resolve().parent
ROOT = TOOLS.parent


def bench_modules() -> list[Path]:
    return sorted(TOOLS.glob("bench_*.py"))


def load(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(TOOLS))
    spec.loader.exec_module(module)
    return module


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--only", nargs="*", default=None, help="bench module stems, e.g. bench_lcm")
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "bench.json")
    args = parser.parse_args(argv)
    results: dict = {}
    failed = False
    for path in bench_modules():
        if args.only and path.stem not in args.only:
            continue
        t0 = time.monotonic()
        print(f"[bench] {path.stem} ...", flush=True)
        try:
            results.update(load(path).run())
        except Exception:  # noqa: BLE001 - record and continue with the other benches
            failed = True
            results[path.stem] = {"error": traceback.format_exc(limit=3)}
        print(f"[bench] {path.stem} done in {time.monotonic() - t0:.1f} s", flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    previous = json.loads(args.out.read_text()) if args.out.exists() and args.only else {}
    previous.update(results)
    args.out.write_text(json.dumps(previous, indent=2, sort_keys=True) + "\n")
    print(json.dumps(results, indent=2, sort_keys=True))
    print(f"wrote {args.out}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
