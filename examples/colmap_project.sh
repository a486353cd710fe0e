#!/usr/bin/env bash
# An existing COLMAP project, with varcal as its matcher: colmap feature_extractor registers the
# images and cameras, `varcal match --overwrite 1` replaces COLMAP's SIFT features and matches by
# Harris corners, correlation matching and Trivedi's poses with their covariances, colmap mapper
# reconstructs from them, and `varcal compare` sets each pair's two-view estimate against the
# bundle-adjusted model, under varcal's covariance.
#
#   examples/colmap_project.sh [OUT] [IMAGE_DIR CAMERA_MODEL CAMERA_PARAMS]
#
# Without images: left01..06.jpg and right01..06.jpg of Debian's opencv-doc (one fixed stereo rig,
# left_intrinsics.yml as FULL_OPENCV for both cameras). Mind that the chessboard moves between the
# six times while the room stays: pairs of different times see two motions, and no single rigid
# model fits them all, so compare reports the disagreement of those pairs; use a rigid scene
# (e.g. the EuRoC frames of tests/compare_test.cc) to check the covariance.
#
# Output (default out/colmap_project): database.db, sparse/0, compare/ (pairs.csv, summary.json,
# distance_distribution.png, differences_vs_inliers.png). VARCAL=path/to/varcal to use another
# build than build/varcal.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
root=$(pwd)
out=${1:-$root/out/colmap_project}
varcal=${VARCAL:-$root/build/varcal}
export QT_QPA_PLATFORM=offscreen

rm -rf "$out"
mkdir -p "$out"
if [[ $# -ge 4 ]]; then
  images=$2
  model=$3
  params=$4
else
  data=/usr/share/doc/opencv-doc/examples/data
  images=$out/images
  mkdir -p "$images/L" "$images/R"
  for k in 01 02 03 04 05 06; do
    cp "$data/left$k.jpg" "$images/L/"
    cp "$data/right$k.jpg" "$images/R/"
  done
  # left_intrinsics.yml (OpenCV's 5 coefficients as FULL_OPENCV), principal point + 0.5.
  model=FULL_OPENCV
  params="535.9157,535.9157,342.7832,236.0708,-0.26637,-0.038589,0.0017832,-0.00028122,0.23839,0,0,0"
fi

echo "colmap_project: colmap feature_extractor" >&2
colmap feature_extractor --database_path "$out/database.db" --image_path "$images" \
  --ImageReader.camera_model "$model" --ImageReader.single_camera 1 \
  --ImageReader.camera_params "$params" --SiftExtraction.use_gpu 0 > "$out/feature_extractor.log"

echo "colmap_project: varcal match --overwrite 1 (replaces the SIFT features)" >&2
"$varcal" match --database_path "$out/database.db" --image_path "$images" --overwrite 1 \
  --backup 0 --Trivedi.sigma_px 0.5

echo "colmap_project: colmap mapper" >&2
mkdir -p "$out/sparse"
colmap mapper --database_path "$out/database.db" --image_path "$images" \
  --output_path "$out/sparse" --Mapper.ba_refine_focal_length 0 \
  --Mapper.ba_refine_extra_params 0 --random_seed 0 > "$out/mapper.log"

echo "colmap_project: varcal compare" >&2
"$varcal" compare --database_path "$out/database.db" --model_path "$out/sparse/0" \
  --output_path "$out/compare"
cat "$out/compare/summary.json"
