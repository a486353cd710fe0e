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
# convention), and the ground truth as a COLMAP text model (quaternion from R, Shepperd's method),
# its image ids in name order as both databases number the images.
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
}' <(sort -k1,1 "$data/templeSR_par.txt") > "$out/ground_truth/images.txt"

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

echo "== the images' own reference: bundle adjustment at the truth's K, from the truth's poses"
# COLMAP's SIFT tracks triangulated at fixed poses, observations over 1 px dropped, then the poses
# adjusted with the intrinsics held at the truth's; three rounds, each from the last one's poses.
# The ground truth's poses are themselves off (README, varcal compare): this model
# says what the images say at the truth's K, and compare takes its own uncertainty into account.
# "initial -> final" reprojection cost of a colmap bundle adjustment's log.
cost_change() { awk '/Initial cost/ {a = $4} /Final cost/ {b = $4} END {print a " -> " b}' "$1"; }
# The poses go in under colmap.db's image ids (its feature_extractor numbers them as it reads).
sqlite3 -separator ' ' "$out/colmap.db" "select name, image_id from images" > "$out/colmap_ids.txt"
poses=$out/ground_truth
for round in 1 2 3; do
  dir=$out/images_reference/round$round
  mkdir -p "$dir/poses" "$dir/triangulated" "$dir/filtered" "$dir/adjusted"
  cp "$poses/cameras.txt" "$dir/poses/"
  awk 'NR == FNR { id[$1] = $2; next }
       !/^#/ { if (++n % 2) { $1 = id[$10]; print } else print "" }' \
    "$out/colmap_ids.txt" "$poses/images.txt" > "$dir/poses/images.txt"
  : > "$dir/poses/points3D.txt"
  colmap point_triangulator --database_path "$out/colmap.db" --image_path "$data" \
    --input_path "$dir/poses" --output_path "$dir/triangulated" \
    --Mapper.ba_refine_focal_length 0 --Mapper.ba_refine_principal_point 0 \
    --Mapper.ba_refine_extra_params 0 > "$dir/triangulate.log" 2>&1
  colmap point_filtering --input_path "$dir/triangulated" --output_path "$dir/filtered" \
    --max_reproj_error 1 > "$dir/filter.log" 2>&1
  colmap bundle_adjuster --input_path "$dir/filtered" --output_path "$dir/adjusted" \
    --BundleAdjustment.refine_focal_length 0 --BundleAdjustment.refine_principal_point 0 \
    --BundleAdjustment.refine_extra_params 0 > "$dir/adjust.log" 2>&1
  colmap model_converter --input_path "$dir/adjusted" --output_path "$dir/adjusted" \
    --output_type TXT > /dev/null 2>&1
  echo "round $round: reprojection cost $(cost_change "$dir/adjust.log") px"
  poses=$dir/adjusted
done
rm -rf "$out/images_reference/model"
cp -r "$poses" "$out/images_reference/model"
# The other way round: the truth's poses held, its K adjusted on the first round's tracks.
dir=$out/images_reference/truth_poses_k_adjusted
mkdir -p "$dir"
colmap bundle_adjuster --input_path "$out/images_reference/round1/filtered" --output_path "$dir" \
  --BundleAdjustment.refine_extrinsics 0 --BundleAdjustment.refine_principal_point 1 \
  --BundleAdjustment.refine_extra_params 0 > "$dir.log" 2>&1
colmap model_converter --input_path "$dir" --output_path "$dir" --output_type TXT > /dev/null 2>&1
echo "the truth's poses with K adjusted: reprojection cost $(cost_change "$dir.log") px, K $(awk '!/^#/ {print $5, $6, $7, $8}' "$dir/cameras.txt")"

echo "== varcal with least-squares matching and the empirical variance factor"
"$varcal" import --format list --input_path "$out/list.txt" --image_path "$data" \
  --database_path "$out/varcal_lsm.db" > /dev/null
"$varcal" match --database_path "$out/varcal_lsm.db" --image_path "$data" \
  --pairs_path "$out/pairs.txt" --report_path "$out/varcal_lsm_pairs.csv" \
  --Matching.image_rotations 0,180 --LeastSquares.enabled 1 \
  --Trivedi.covariance_scaling empirical 2>/dev/null | grep "empirical variance factor"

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
echo -n "two-view errors, varcal with least-squares matching:  "
python3 examples/two_view_ground_truth.py "$out/varcal_lsm.db" "$data/templeSR_par.txt"
echo -n "the images' own reference against the truth, all pairs:  "
python3 examples/two_view_ground_truth.py "$out/images_reference/model" "$data/templeSR_par.txt"
echo "== varcal compare against the ground truth and against the images' own reference"
"$varcal" compare --database_path "$out/varcal.db" --model_path "$out/ground_truth" \
  --output_path "$out/compare"
"$varcal" compare --database_path "$out/varcal.db" \
  --model_path "$out/images_reference/model" --output_path "$out/compare_reference" | sed -n 1p
"$varcal" compare --database_path "$out/varcal_lsm.db" --model_path "$out/ground_truth" \
  --output_path "$out/compare_lsm" | sed -n 1p
"$varcal" compare --database_path "$out/varcal_lsm.db" \
  --model_path "$out/images_reference/model" --output_path "$out/compare_lsm_reference" | sed -n 1p
echo "== varcal check: the covariances against the data alone (rotation loops, split halves)"
"$varcal" check --database_path "$out/varcal.db" --output_path "$out/check"
