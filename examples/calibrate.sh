#!/usr/bin/env bash
# Intrinsic calibration with `varcal calibrate`.
# 1. Debian's opencv-doc stereo chessboards (left01..14, right01..14, 9x6 inner corners): both
#    cameras calibrated from their own images (OPENCV), written into a COLMAP project with their
#    covariances, then `varcal match` on the 13 stereo pairs with those cameras, so that every
#    pose covariance carries the intrinsics' uncertainty.
# 2. The calibration exercise's object: a checkerboard (27 mm squares) on two orthogonal planes,
#    one photograph, clicked points (../shared/data; skipped when absent): the DLT and the Gold
#    Standard on the exercise's 6, 10 and 140 points side by side, then the 140 clicks refined to
#    sub-pixel corners, and the camera written into a COLMAP database with its covariance.
#
# The clicks were made in MATLAB (the first pixel's centre at (1, 1)): --pixel_convention matlab
# moves them to COLMAP's (0.5, 0.5), which shifts cx and cy by -0.5 px and changes nothing else.
#
# Usage: examples/calibrate.sh [output folder (default out/calibrate)]; VARCAL=path/to/varcal to
# use another build than build/varcal.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
out=${1:-out/calibrate}
varcal=${VARCAL:-build/varcal}
rm -rf "$out"
mkdir -p "$out"

opencv=/usr/share/doc/opencv-doc/examples/data
if [ -f "$opencv/left01.jpg" ]; then
  stereo="$out/stereo"
  mkdir -p "$stereo/images/L" "$stereo/images/R"
  {
    # Guessed cameras (f = 1.2 x 640, as colmap feature_extractor would), replaced below.
    echo "camera L OPENCV 640 480 768 768 320 240 0 0 0 0"
    echo "camera R OPENCV 640 480 768 768 320 240 0 0 0 0"
    for k in 01 02 03 04 05 06 07 08 09 11 12 13 14; do
      cp "$opencv/left$k.jpg" "$stereo/images/L/"
      cp "$opencv/right$k.jpg" "$stereo/images/R/"
      echo "image L/left$k.jpg L"
      echo "image R/right$k.jpg R"
      echo "pair L/left$k.jpg R/right$k.jpg"
    done
  } > "$stereo/list.txt"
  "$varcal" import --format list --input_path "$stereo/list.txt" --image_path "$stereo/images" \
    --database_path "$stereo/database.db" --pairs_path "$stereo/pairs.txt"
  for side in L R; do
    echo "== opencv-doc, camera $side from its 13 chessboards"
    camera_id=$([ "$side" = L ] && echo 1 || echo 2)
    "$varcal" calibrate --image_path "$stereo/images/$side" --board_size 9x6 --square_size_m 0.025 \
      --camera_model OPENCV --output_path "$stereo/calibration_$side" \
      --database_path "$stereo/database.db" --camera_id "$camera_id"
  done
  echo "== opencv-doc, varcal match on the 13 stereo pairs with the calibrated cameras"
  "$varcal" match --database_path "$stereo/database.db" --image_path "$stereo/images" \
    --pairs_path "$stereo/pairs.txt" --Trivedi.sigma_px 0.5 --report_path "$stereo/match_report.csv"
  echo "== opencv-doc, the pairs fused into the rig's calibration (intrinsics' part included)"
  "$varcal" rig --database_path "$stereo/database.db" --pairs_path "$stereo/pairs.txt" \
    --output_path "$stereo/rig"
else
  echo "calibrate: opencv-doc's images are absent; skipping the stereo chessboards"
fi

data=${VARCAL_SHARED_DATA:-$(pwd)/../shared/data}/calibration_two_planes_eth
if [ ! -d "$data" ]; then
  echo "calibrate: $data is absent; skipping the two-plane exercise"
  exit 0
fi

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
