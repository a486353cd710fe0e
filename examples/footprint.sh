#!/usr/bin/env bash
# Where each aerial photograph lies on the ground: the COPR kite photographs (Coal Oil Point
# Reserve, ../shared/data/footprint_copr_aerial) with their ground control points, as a user of a
# COLMAP project would take them: colmap's SIFT features and matches, `varcal refine` for the
# pairs' poses, colmap mapper for the model, then `varcal footprint` with the control points.
#
#   examples/footprint.sh [OUT] [AERIAL_DIR]
#
# Only the 22 images that hold control points are reconstructed (colmap's SIFT on all 41 takes
# about 20 minutes on two cores; on these about 5). IMG_0031.jpg's observations are left out (its
# list gives gcp04 and gcp00 the same pixel; see the data's README).
#
# Output (default out/footprint): database.db, sparse/0, footprint/ (footprints.geojson,
# footprints.csv, gcp_report.csv, coverage.png). VARCAL=path/to/varcal to use another build than
# build/varcal.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
root=$(pwd)
out=${1:-$root/out/footprint}
aerial=${2:-${VARCAL_SHARED_DATA:-$root/../shared/data}/footprint_copr_aerial}
varcal=${VARCAL:-$root/build/varcal}
export QT_QPA_PLATFORM=offscreen

if [[ ! -f "$aerial/gcp_list.txt" ]]; then
  echo "footprint: error: no $aerial/gcp_list.txt; give the aerial folder as the second argument" >&2
  exit 2
fi
rm -rf "$out"
mkdir -p "$out/images" "$out/sparse"
for name in $(tail -n +2 "$aerial/gcp_list.txt" | awk '{print $6}' | sort -u); do
  ln -s "$aerial/images/$name" "$out/images/$name"
done

echo "footprint: colmap feature_extractor ($(ls "$out/images" | wc -l) images)" >&2
colmap feature_extractor --database_path "$out/database.db" --image_path "$out/images" \
  --ImageReader.single_camera 1 --ImageReader.camera_model SIMPLE_RADIAL \
  --SiftExtraction.use_gpu 0 --SiftExtraction.num_threads 1 > "$out/feature_extractor.log"
echo "footprint: colmap exhaustive_matcher" >&2
colmap exhaustive_matcher --database_path "$out/database.db" --SiftMatching.use_gpu 0 \
  --SiftMatching.num_threads 1 > "$out/exhaustive_matcher.log"
echo "footprint: varcal refine" >&2
"$varcal" refine --database_path "$out/database.db" --overwrite 1 --backup 0 > "$out/refine.log"
echo "footprint: colmap mapper" >&2
colmap mapper --database_path "$out/database.db" --image_path "$out/images" \
  --output_path "$out/sparse" --random_seed 0 --Mapper.num_threads 2 > "$out/mapper.log"

echo "footprint: varcal footprint" >&2
"$varcal" footprint --model_path "$out/sparse/0" --gcp_path "$aerial/gcp_list.txt" \
  --gcp_exclude_images IMG_0031.jpg --output_path "$out/footprint" --overwrite 1
