#!/usr/bin/env bash
# Opens the main job's BVH in Blender (Blender 4.2 as the `bpy` Python module, ~350 MB, installed
# into a virtual environment on first use) and checks bones, frames, frame rate and joint
# positions against ggflow's own reading. Not part of the test suite: it downloads Blender.
#   bash tests/blender/run.sh [FILE.bvh]     (default: the offline graph on the bundled clip)
set -euo pipefail
cd "$(dirname "$0")/../.."
venv="${BLENDER_VENV:-${TMPDIR:-/tmp}/ggflow-bpy}"
if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c "import bpy" 2>/dev/null; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet "bpy==4.2.0" numpy
fi
bvh="${1:-}"
if [ -z "$bvh" ]; then
    work=$(mktemp -d)
    trap 'rm -rf "$work"' EXIT
    cargo run --release --quiet --bin ggflow -- run graphs/offline.ron -i tests/fixtures/arctic_a0007.wav -o "$work/arctic_a0007.bvh" >/dev/null 2>&1
    bvh="$work/arctic_a0007.bvh"
fi
"$venv/bin/python" tests/blender/check_bvh.py "$bvh" | grep -E "^(ok|FAIL|Blender) " # Blender's own progress lines left out
