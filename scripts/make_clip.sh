#!/usr/bin/env bash
# Test clips with a known answer, made from an annotated photo: the photo seen through a
# window that pans and zooms along a smooth path, encoded as mp4, and truth.jsonl with every
# frame's keypoints (the annotation carried along the path). The clip is made, never
# committed. Then the tracker and per-frame detection are scored on it.
#
#   scripts/make_clip.sh PHOTO.jpg KEYPOINTS.json OUT_DIR [wildhand clip flags...]
#   scripts/make_clip.sh ../shared/reference/wild/image_0.jpg ../shared/reference/wild/image_0.json out/clip0
#   scripts/make_clip.sh my.jpg my.json out/mine --periods 2,1.5,2.5 --pan 0.3,0.2 --seed 7
#
# Needs ffmpeg (Debian: apt-get install ffmpeg) and the detector's models (wildhand
# detector fetch). WILDHAND=path/to/wildhand picks the binary (default: cargo's release one).
set -euo pipefail
[ $# -ge 3 ] || { sed -n 2,12p "$0"; exit 2; }
photo=$1 keypoints=$2 out=$3
shift 3
cd "$(dirname "$0")/.."
if [ -z "${WILDHAND:-}" ]; then
  cargo build --release -q -p wildhand
  WILDHAND=target/release/wildhand
fi
mkdir -p "$out"
"$WILDHAND" clip --photo "$photo" --keypoints "$keypoints" --out "$out/clip.mp4" --truth "$out/truth.jsonl" "$@"
echo "== tracked"
"$WILDHAND" video --input "$out/clip.mp4" --truth "$out/truth.jsonl" --out "$out/tracked"
echo "== per frame"
"$WILDHAND" video --input "$out/clip.mp4" --truth "$out/truth.jsonl" --out "$out/per-frame" --per-frame --no-overlay --no-glb
