#!/usr/bin/env bash
# varcal against COLMAP's own SIFT matching on the Middlebury temple sparse ring (16 calibrated
# views, ../shared/data; skipped when absent): images registered by colmap mapper from each
# database, and the error of the two-view estimates against the ground-truth cameras (varcal's
# from `varcal match`, COLMAP's from exhaustive_matcher --SiftMatching.compute_relative_pose 1),
# all pairs and the pairs both have. varcal compare also checks varcal's covariances against the
# ground truth, written as a COLMAP text model.
#
# Usage: examples/temple.sh [output folder (default out/temple)]; VARCAL=path/to/varcal to use
# another build than build/varcal.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
data=${VARCAL_SHARED_DATA:-$(pwd)/../shared/data}/middlebury_temple_sparse_ring
out=${1:-out/temple}
varcal=${VARCAL:-build/varcal}
if [ ! -d "$data" ]; then
  echo "temple: $data is absent; skipping"
  exit 0
fi
rm -rf "$out"
mkdir -p "$out/varcal_sparse" "$out/colmap_sparse" "$out/ground_truth"

# One PINHOLE camera from K (the same for every view; principal point + 0.5 for COLMAP's pixel
# convention), and the ground truth as a COLMAP text model (quaternion from R, Shepperd's method).
camera="1520.4,1525.9,302.82,247.37"
{
  echo "camera K PINHOLE 640 480 ${camera//,/ }"
  for image in "$data"/*.png; do echo "image $(basename "$image") K"; done
} > "$out/list.txt"
echo "1 PINHOLE 640 480 ${camera//,/ }" > "$out/ground_truth/cameras.txt"
: > "$out/ground_truth/points3D.txt"
awk 'NR > 1 && NF >= 22 {
  a = $11; b = $12; c = $13; d = $14; e = $15; f = $16; g = $17; h = $18; k = $19
  if (a + e + k > 0) { s = 2 * sqrt(1 + a + e + k); w = s / 4; x = (h - f) / s; y = (c - g) / s; z = (d - b) / s }
  else if (a > e && a > k) { s = 2 * sqrt(1 + a - e - k); w = (h - f) / s; x = s / 4; y = (b + d) / s; z = (c + g) / s }
  else if (e > k) { s = 2 * sqrt(1 + e - a - k); w = (c - g) / s; x = (b + d) / s; y = s / 4; z = (f + h) / s }
  else { s = 2 * sqrt(1 + k - a - e); w = (d - b) / s; x = (c + g) / s; y = (f + h) / s; z = s / 4 }
  printf "%d %.17g %.17g %.17g %.17g %.17g %.17g %.17g 1 %s\n\n", ++n, w, x, y, z, $20, $21, $22, $1
}' "$data/templeSR_par.txt" > "$out/ground_truth/images.txt"

echo "== varcal: import, match (exhaustive), colmap mapper"
"$varcal" import --format list --input_path "$out/list.txt" --image_path "$data" \
  --database_path "$out/varcal.db" --pairs_path "$out/pairs.txt"
# Some views of the ring are upside down and correlation patches do not turn with the image: each
# pair is also matched with the second image's patches turned by 180 degrees, and the turn with
# more matches is kept (column image2_rotation_deg of the report).
"$varcal" match --database_path "$out/varcal.db" --image_path "$data" \
  --pairs_path "$out/pairs.txt" --report_path "$out/varcal_pairs.csv" \
  --Matching.image_rotations 0,180
colmap mapper --database_path "$out/varcal.db" --image_path "$data" \
  --output_path "$out/varcal_sparse" > "$out/varcal_mapper.log" 2>&1 || true

echo "== COLMAP: feature_extractor, exhaustive_matcher with relative poses, mapper"
colmap feature_extractor --database_path "$out/colmap.db" --image_path "$data" \
  --ImageReader.camera_model PINHOLE --ImageReader.camera_params "$camera" \
  --ImageReader.single_camera 1 --SiftExtraction.use_gpu 0 > "$out/colmap_features.log" 2>&1
colmap exhaustive_matcher --database_path "$out/colmap.db" --SiftMatching.use_gpu 0 \
  --SiftMatching.compute_relative_pose 1 > "$out/colmap_matching.log" 2>&1
colmap mapper --database_path "$out/colmap.db" --image_path "$data" \
  --output_path "$out/colmap_sparse" > "$out/colmap_mapper.log" 2>&1 || true

registered() {
  local best=0 model n
  for model in "$1"/*/; do
    [ -d "$model" ] || continue
    n=$(colmap model_analyzer --path "$model" 2>&1 | awk '/Registered images/ {print $NF}')
    [ "${n:-0}" -gt "$best" ] && best=$n
  done
  echo "$best"
}
echo "== results"
echo "registered by colmap mapper (largest model, of 16): varcal $(registered "$out/varcal_sparse"), COLMAP SIFT $(registered "$out/colmap_sparse")"
echo -n "two-view errors, varcal, all its pairs:  "
python3 examples/two_view_ground_truth.py "$out/varcal.db" "$data/templeSR_par.txt"
echo -n "two-view errors, COLMAP, all its pairs:  "
python3 examples/two_view_ground_truth.py "$out/colmap.db" "$data/templeSR_par.txt"
echo -n "two-view errors, varcal, common pairs:   "
python3 examples/two_view_ground_truth.py "$out/varcal.db" "$data/templeSR_par.txt" "$out/colmap.db"
echo -n "two-view errors, COLMAP, common pairs:   "
python3 examples/two_view_ground_truth.py "$out/colmap.db" "$data/templeSR_par.txt" "$out/varcal.db"
echo "== varcal compare against the ground truth"
"$varcal" compare --database_path "$out/varcal.db" --model_path "$out/ground_truth" \
  --output_path "$out/compare"
echo "== varcal check: the covariances against the data alone (rotation loops, split halves)"
"$varcal" check --database_path "$out/varcal.db" --output_path "$out/check"
