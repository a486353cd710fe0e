#!/usr/bin/env bash
# varcal's main job on real photographs, from a fresh Debian 12 machine (run as root the first
# time: it installs the packages it lacks, then builds).
#
# The 13 stereo pairs left/rightNN.jpg of Debian's opencv-doc were taken by one fixed stereo rig:
# colmap extracts SIFT features and matches the 13 pairs, then `varcal refine` replaces colmap's
# geometric verification with Trivedi's estimate and its covariance. Because the rig is fixed,
# all 13 estimates describe the same relative pose: the per-pair standard deviations can be
# compared with the spread between pairs. Finally colmap mapper reconstructs from varcal's output.
#
# Output (default out/demo): database.db, pairs.txt, refine_report.csv, export.json, sparse/.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
root=$(pwd)
out=${1:-$root/out/demo}

scripts/setup.sh
export QT_QPA_PLATFORM=offscreen
data=/usr/share/doc/opencv-doc/examples/data

rm -rf "$out"
mkdir -p "$out/images/L" "$out/images/R"
: > "$out/pairs.txt"
for k in 01 02 03 04 05 06 07 08 09 11 12 13 14; do
  cp "$data/left$k.jpg" "$out/images/L/"
  cp "$data/right$k.jpg" "$out/images/R/"
  echo "L/left$k.jpg R/right$k.jpg" >> "$out/pairs.txt"
done

# left_intrinsics.yml (OpenCV's 5 coefficients as FULL_OPENCV), principal point +0.5 for COLMAP's
# pixel convention. The right camera of this rig is taken to be alike.
params="535.9157,535.9157,342.7832,236.0708,-0.26637,-0.038589,0.0017832,-0.00028122,0.23839,0,0,0"
echo "demo: colmap feature_extractor and matches_importer (SIFT, CPU)" >&2
colmap feature_extractor --database_path "$out/database.db" --image_path "$out/images" \
  --SiftExtraction.use_gpu 0 --ImageReader.camera_model FULL_OPENCV \
  --ImageReader.single_camera_per_folder 1 --ImageReader.camera_params "$params" > "$out/colmap.log" 2>&1
colmap matches_importer --database_path "$out/database.db" --match_list_path "$out/pairs.txt" \
  --match_type pairs --SiftMatching.use_gpu 0 >> "$out/colmap.log" 2>&1

echo "demo: varcal refine (replaces colmap's verification; the database is backed up first)" >&2
build/varcal refine --database_path "$out/database.db" --pairs_path "$out/pairs.txt" \
  --overwrite 1 --Trivedi.sigma_px 0.5 --report_path "$out/refine_report.csv"
build/varcal export --database_path "$out/database.db" --output_path "$out/export.json"

echo "demo: the 13 estimates of one rig (rotation about x, y, z and azimuth, elevation, degrees):"
python3 - "$out/refine_report.csv" <<'PY'
import csv, statistics, sys
rows = [r for r in csv.DictReader(open(sys.argv[1])) if r["status"] == "ok"]
keys = ["rotation_x_deg", "rotation_y_deg", "rotation_z_deg", "azimuth_deg", "elevation_deg"]
for r in rows:
    print("  %-26s %4s inliers  " % (r["name1"] + " " + r["name2"], r["num_inliers"]) +
          "  ".join("%8.3f" % float(r[k]) for k in keys))
if len(rows) > 1:
    print("  spread between pairs (std):    " +
          "  ".join("%8.3f" % statistics.stdev(float(r[k]) for r in rows) for k in keys))
PY

echo "demo: colmap mapper on varcal's two-view geometries" >&2
mkdir -p "$out/sparse"
colmap mapper --database_path "$out/database.db" --image_path "$out/images" \
  --output_path "$out/sparse" --Mapper.ba_refine_focal_length 0 \
  --Mapper.ba_refine_extra_params 0 >> "$out/colmap.log" 2>&1
for model in "$out"/sparse/*/; do
  [ -f "$model/images.bin" ] || continue
  echo "demo: model $(basename "$model"): $(od -An -t u8 -N 8 "$model/images.bin" | tr -d ' ') images registered"
done
echo "demo: results in $out"
