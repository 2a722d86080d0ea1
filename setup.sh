#!/usr/bin/env bash
# Sets up ggflow (Rust toolchain from rustup is the only prerequisite) and runs the main job on the
# embedded default input. Usage: ./setup.sh [INPUT.wav] [OUTPUT]
set -euo pipefail
cd "$(dirname "$0")"
if ! command -v cargo >/dev/null; then
    echo "ggflow needs a Rust toolchain: https://rustup.rs" >&2
    exit 1
fi
cargo build --release --bin ggflow
input="${1:-tests/fixtures/arctic_a0007.wav}"
output="${2:-out/arctic_a0007.bvh}"
mkdir -p "$(dirname "$output")"
"${CARGO_TARGET_DIR:-target}/release/ggflow" run graphs/offline.ron -i "$input" -o "$output"
echo "wrote $output and ${output%.*}.timeline.json"
