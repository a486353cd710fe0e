#!/usr/bin/env bash
# Intrinsic calibration with `varcal calibrate`. The calibration exercise's object: a checkerboard
# (27 mm squares) on two orthogonal planes, one photograph, clicked points (../shared/data;
# skipped when absent): the DLT and the Gold Standard on the exercise's 6, 10 and 140 points side
# by side, then the 140 clicks refined to sub-pixel corners, and the camera written into a new
# COLMAP database with its covariance.
#
# The clicks were made in MATLAB (the first pixel's centre at (1, 1)): --pixel_convention matlab
# moves them to COLMAP's (0.5, 0.5), which shifts cx and cy by -0.5 px and changes nothing else.
#
# Usage: examples/calibrate.sh [output folder (default out/calibrate)]; VARCAL=path/to/varcal to
# use another build than build/varcal.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
data=${VARCAL_SHARED_DATA:-$(pwd)/../shared/data}/calibration_two_planes_eth
out=${1:-out/calibrate}
varcal=${VARCAL:-build/varcal}
if [ ! -d "$data" ]; then
  echo "calibrate: $data is absent; skipping"
  exit 0
fi
rm -rf "$out"
mkdir -p "$out"

for n in 6 10 140; do
  echo "== two planes, $n clicked points"
  "$varcal" calibrate --points_path "$data/points_$n.txt" --image_path "$data/image001.jpg" \
    --pixel_convention matlab --output_path "$out/two_planes_$n"
done
echo "== two planes, 140 points refined to sub-pixel corners, the OPENCV camera into a database"
# A project whose camera 1 has a guessed focal length, as colmap feature_extractor would make it;
# the calibration replaces it and records its covariance (varcal_camera_covariances).
printf 'camera C OPENCV 1600 1200 1920 1920 800 600 0 0 0 0\nimage image001.jpg C\n' > "$out/list.txt"
"$varcal" import --format list --input_path "$out/list.txt" --image_path "$data" \
  --database_path "$out/database.db" >/dev/null
"$varcal" calibrate --points_path "$data/points_140.txt" --image_path "$data/image001.jpg" \
  --pixel_convention matlab --refine_points 1 --camera_model OPENCV \
  --output_path "$out/two_planes_140_refined" --database_path "$out/database.db" --camera_id 1
echo "calibrate: results in $out (points.png, residuals.png, projection_std.png of each)"
