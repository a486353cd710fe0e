#!/usr/bin/env bash
# Bench (not a test): wall time of `varcal match` against `colmap feature_extractor` +
# `colmap matches_importer` (CPU, SIFT) on the same 13 stereo pairs of opencv-doc's 26 images
# left/rightNN.jpg, run one after the other in this script. Prints both times and the ratio.
#   tests/match_vs_colmap_bench.sh [work_dir]   (after scripts/setup.sh)
# VARCAL_BIN=<path> runs another build's varcal (default: build/varcal).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
root=$(pwd)
work=${1:-/tmp/varcal_match_bench}
data=/usr/share/doc/opencv-doc/examples/data
export QT_QPA_PLATFORM=offscreen

rm -rf "$work"
mkdir -p "$work/images/L" "$work/images/R"
: > "$work/pairs.txt"
for k in 01 02 03 04 05 06 07 08 09 11 12 13 14; do
  cp "$data/left$k.jpg" "$work/images/L/"
  cp "$data/right$k.jpg" "$work/images/R/"
  echo "L/left$k.jpg R/right$k.jpg" >> "$work/pairs.txt"
done
params="535.9157,535.9157,342.7832,236.0708,-0.26637,-0.038589,0.0017832,-0.00028122,0.23839,0,0,0"
camera=(--ImageReader.camera_model FULL_OPENCV --ImageReader.single_camera_per_folder 1
        --ImageReader.camera_params "$params")

now() { date +%s.%N; }
start=$(now)
"${VARCAL_BIN:-$root/build/varcal}" match --database_path "$work/varcal.db" --image_path "$work/images" \
  --pairs_path "$work/pairs.txt" "${camera[@]}" --Trivedi.sigma_px 0.5 > "$work/varcal.log" 2>&1
varcal_s=$(awk -v a="$(now)" -v b="$start" 'BEGIN { print a - b }')

start=$(now)
colmap feature_extractor --database_path "$work/colmap.db" --image_path "$work/images" \
  --SiftExtraction.use_gpu 0 "${camera[@]}" > "$work/colmap.log" 2>&1
colmap matches_importer --database_path "$work/colmap.db" --match_list_path "$work/pairs.txt" \
  --match_type pairs --SiftMatching.use_gpu 0 >> "$work/colmap.log" 2>&1
colmap_s=$(awk -v a="$(now)" -v b="$start" 'BEGIN { print a - b }')

echo "13 stereo pairs, 26 images, $(nproc) cores"
printf "varcal match:                                  %6.2f s  (%s)\n" "$varcal_s" "$(tail -1 "$work/varcal.log")"
printf "colmap feature_extractor + matches_importer:   %6.2f s\n" "$colmap_s"
printf "ratio colmap / varcal:                         %6.1f\n" "$(awk -v a="$colmap_s" -v b="$varcal_s" 'BEGIN { print a / b }')"
