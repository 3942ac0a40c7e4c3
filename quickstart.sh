#!/usr/bin/env bash
# Build Spate and run the main job (the guide's 1-D wet-bed dam break), printing where the
# output went. Usage: ./quickstart.sh [SCENE.json [OUT_DIR]]
set -euo pipefail
cd "$(dirname "$0")"
scene=${1:-jobs/dam-break-1d-wet.json}
name=$(basename "$scene" .json)
out=${2:-out/$name}
cargo build --release -p spate -p spate-worker
rm -rf "$out"
cargo run --release -q -p spate -- run "$scene" --out "$out"
echo
echo "frames:      $out/output/frames.csv (one CSV per output time beside it)"
echo "checkpoints: $out/checkpoints/"
echo "log:         $out/log.jsonl"
