"""Regenerate the Python LCM bindings in lcmtypes/ldlcm from lcmtypes/*.lcm.

Runs the ``lcm-gen`` shipped in the ``lcm`` wheel (never a system one, so the
output matches the installed runtime). The output is checked in;
tests/lcm/test_lcm_bindings.py fails when it differs from a fresh generation.

    python tools/gen_lcmtypes.py            regenerate lcmtypes/ldlcm
    python tools/gen_lcmtypes.py --check    exit 1 if lcmtypes/ldlcm is stale

Other languages (used by the interop tests and tools/build_spy_jar.sh) come
from the same function: ``generate(["-c", "--c-cpath", dir, "--c-hpath", dir])``.
"""

from __future__ import annotations

import argparse
import filecmp
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import lcm

ROOT = Path(__file__).resolve().parent.parent
LCM_DIR = ROOT / "lcmtypes"
PACKAGE = "ldlcm"


def wheel_root() -> Path:
    """site-packages directory of the lcm wheel (holds bin/, lib/, include/, share/java/)."""
    return Path(lcm.__file__).resolve().parent.parent


def lcm_gen_path() -> Path:
    """The lcm-gen executable of the installed lcm wheel."""
    wheel_bin = wheel_root() / "bin" / "lcm-gen"
    if not wheel_bin.exists():
        raise FileNotFoundError(f"lcm-gen not found at {wheel_bin} (it ships in the lcm wheel)")
    return wheel_bin


def lcm_sources() -> list[Path]:
    """The wire contract: every lcmtypes/*.lcm, sorted."""
    return sorted(LCM_DIR.glob("*.lcm"))


def generate(lang_args: list[str]) -> None:
    """Run the wheel's lcm-gen with ``lang_args`` over every .lcm source."""
    subprocess.run([str(lcm_gen_path()), *lang_args, *map(str, lcm_sources())], check=True)


def generate_python(out_dir: Path) -> Path:
    """Generate the Python package into ``out_dir``; returns ``out_dir / 'ldlcm'``."""
    generate(["--python", "--ppath", str(out_dir)])
    return out_dir / PACKAGE


def stale_files(checked_in: Path = LCM_DIR / PACKAGE) -> list[str]:
    """Names of files that differ between ``checked_in`` and a fresh generation."""
    with tempfile.TemporaryDirectory() as tmp:
        fresh = generate_python(Path(tmp))
        want = {p.name for p in fresh.glob("*.py")}
        have = {p.name for p in checked_in.glob("*.py")} if checked_in.is_dir() else set()
        differ = sorted(want ^ have)
        differ += sorted(n for n in want & have
                         if not filecmp.cmp(fresh / n, checked_in / n, shallow=False))
        return differ


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--check", action="store_true",
                        help="only compare with a fresh generation; exit 1 if stale")
    args = parser.parse_args(argv)
    target = LCM_DIR / PACKAGE
    if args.check:
        stale = stale_files(target)
        if stale:
            print(f"{target} is stale ({', '.join(stale)}): run tools/gen_lcmtypes.py",
                  file=sys.stderr)
            return 1
        return 0
    # Generate aside and swap in, so a type removed from lcmtypes/ leaves no stale module.
    with tempfile.TemporaryDirectory() as tmp:
        fresh = generate_python(Path(tmp))
        if target.exists():
            shutil.rmtree(target)
        shutil.copytree(fresh, target)
    print(f"generated {target} from {len(lcm_sources())} .lcm files")
    return 0


if __name__ == "__main__":
    sys.exit(main())
