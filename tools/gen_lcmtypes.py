"""Regenerate the Python LCM bindings in lcmtypes/ldlcm from lcmtypes/*.lcm.

Runs the ``lcm-gen`` shipped in the ``lcm`` wheel. The output is checked in;
tests/test_lcmtypes.py fails when it differs from a fresh generation.

    python tools/gen_lcmtypes.py [--out DIR]
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path

import lcm

ROOT = Path(__file__).resolve().parent.parent
LCM_DIR = ROOT / "lcmtypes"


def lcm_gen_path() -> Path:
    """The lcm-gen executable of the installed lcm wheel."""
    wheel_bin = Path(lcm.__file__).resolve().parent.parent / "bin" / "lcm-gen"
    if wheel_bin.exists():
        return wheel_bin
    found = shutil.which("lcm-gen")
    if found is None:
        raise FileNotFoundError("lcm-gen not found (expected in the lcm wheel's bin/)")
    return Path(found)


def lcm_sources() -> list[Path]:
    return sorted(LCM_DIR.glob("*.lcm"))


def generate(lang_args: list[str]) -> None:
    subprocess.run([str(lcm_gen_path()), *lang_args, *map(str, lcm_sources())], check=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=LCM_DIR, help="directory that receives ldlcm/")
    args = parser.parse_args(argv)
    generate(["--python", "--ppath", str(args.out)])
    return 0


if __name__ == "__main__":
    sys.exit(main())
