#!/usr/bin/env bash
# Build the Java classes of lcmtypes/*.lcm into one jar for lcm-spy, using the
# lcm-gen and lcm.jar of the lcm wheel in the project's venv and the system JDK.
#
#   tools/build_spy_jar.sh [OUT_DIR]     default OUT_DIR: out/lcm-java
#
# Writes OUT_DIR/lddaemon_types.jar (classes ldlcm.<type>) and prints its path.
# Exits 3 when no JDK (javac, jar) is installed: lcm-spy then still runs but
# shows raw bytes only. Launch the spy with tools/lcm_spy (or by hand:
# CLASSPATH=out/lcm-java/lddaemon_types.jar .venv/bin/lcm-spy).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
out="${1:-$root/out/lcm-java}"
py="${PYTHON:-$root/.venv/bin/python}"
wheel="$("$py" -c 'import lcm, pathlib; print(pathlib.Path(lcm.__file__).resolve().parent.parent)')"
lcm_gen="$wheel/bin/lcm-gen"
lcm_jar="$wheel/share/java/lcm.jar"
for f in "$lcm_gen" "$lcm_jar"; do
  [ -e "$f" ] || { echo "build_spy_jar: $f missing (it ships in the lcm wheel)" >&2; exit 1; }
done
if ! command -v javac >/dev/null || ! command -v jar >/dev/null; then
  echo "build_spy_jar: no JDK (javac, jar) found; install one (e.g. openjdk-17-jdk-headless)" >&2
  exit 3
fi
rm -rf "$out/src" "$out/classes"
mkdir -p "$out/src" "$out/classes"
"$lcm_gen" --java --jpath "$out/src" "$root"/lcmtypes/*.lcm
find "$out/src" -name '*.java' -print0 | xargs -0 javac -nowarn -source 8 -target 8 \
  -Xlint:-options -cp "$lcm_jar" -d "$out/classes"
jar cf "$out/lddaemon_types.jar" -C "$out/classes" .
echo "$out/lddaemon_types.jar"
