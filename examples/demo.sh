#!/usr/bin/env bash
# varcal's main job on real photographs, from a fresh Debian 12 machine (run as root the first
# time: it installs the packages it lacks, then builds).
#
# The 26 images left/rightNN.jpg of Debian's opencv-doc were taken by one fixed stereo rig (13
# times, the chessboard moves). `varcal match` detects Harris corners, matches every pair by
# correlation and estimates its relative pose with the covariance; the 13 stereo pairs describe the
# same rig, so their estimates can be compared. colmap mapper then reconstructs from varcal's output.
# Last, the route for an existing COLMAP project: colmap's SIFT matching, then `varcal refine`.
#
# Output (default out/demo): database.db, match_report.csv, export.json, debug/, sparse/,
# colmap.db, refine_report.csv.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
root=$(pwd)
out=${1:-$root/out/demo}

scripts/setup.sh varcal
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

# Each camera its own intrinsics (OPENCV, principal point +0.5 for COLMAP's pixel convention), from
# cv::calibrateCamera on the 13 chessboards of each side (k3 fixed at 0): `build/bench/
# matching_benchmark --benchmark_filter=NONE` prints them. The right camera differs from the left
# by 6 px in focal length and 14 px in principal point; using the left's for both biased every
# stereo pair by up to 1.5 deg.
{
  echo "camera L OPENCV 640 480 536.453 536.405 342.867 236.043 -0.278667 0.0672518 0.00182268 -0.000343755"
  echo "camera R OPENCV 640 480 542.251 541.518 328.813 247.491 -0.277692 0.0886087 -0.000564297 0.00128762"
  for k in 01 02 03 04 05 06 07 08 09 11 12 13 14; do echo "image L/left$k.jpg L"; done
  for k in 01 02 03 04 05 06 07 08 09 11 12 13 14; do echo "image R/right$k.jpg R"; done
} > "$out/cameras.txt"
build/varcal import --format list --input_path "$out/cameras.txt" --image_path "$out/images" \
  --database_path "$out/database.db" --pairs_path "$out/all_pairs.txt"
cp "$out/database.db" "$out/colmap.db"

echo "demo: varcal match (Harris corners, correlation matching, Trivedi pose) on all 325 pairs" >&2
build/varcal match --database_path "$out/database.db" --image_path "$out/images" \
  --Trivedi.sigma_px 0.5 --report_path "$out/match_report.csv" --debug_path "$out/debug"
build/varcal export --database_path "$out/database.db" --output_path "$out/export.json"
echo "demo: varcal check (rotation loops of triplets, split halves of pairs: are the covariances right?)" >&2
build/varcal check --database_path "$out/database.db" --output_path "$out/check"

echo "demo: the 13 stereo pairs are one fixed rig (rotation about x, y, z; azimuth, elevation; degrees):"
python3 - "$out/match_report.csv" <<'PY'
import csv, re, statistics, sys
rows = []
for r in csv.DictReader(open(sys.argv[1])):
    k1, k2 = re.findall(r"(\d+)\.jpg", r["name1"] + r["name2"])
    if r["name1"].startswith("L/") and r["name2"].startswith("R/") and k1 == k2:
        rows.append(r)
keys = ["rotation_x_deg", "rotation_y_deg", "rotation_z_deg", "azimuth_deg", "elevation_deg"]
ok = [r for r in rows if r["status"] == "ok"]
for r in rows:
    values = "  ".join("%8.3f" % float(r[k]) for k in keys) if r["status"] == "ok" else r["status"]
    print("  %-26s %4s inliers  %s" % (r["name1"] + " " + r["name2"], r["num_inliers"], values))
if len(ok) > 1:
    print("  median over the rig:            " +
          "  ".join("%8.3f" % statistics.median(float(r[k]) for r in ok) for k in keys))
PY

echo "demo: colmap mapper on varcal's two-view geometries" >&2
mkdir -p "$out/sparse"
colmap mapper --database_path "$out/database.db" --image_path "$out/images" \
  --output_path "$out/sparse" --Mapper.ba_refine_focal_length 0 \
  --Mapper.ba_refine_extra_params 0 > "$out/colmap.log" 2>&1
for model in "$out"/sparse/*/; do
  [ -f "$model/images.bin" ] || continue
  echo "demo: model $(basename "$model"): $(od -An -t u8 -N 8 "$model/images.bin" | tr -d ' ') of 26 images registered"
done

# The other way in: an existing COLMAP project (SIFT features and matches), whose geometric
# verification varcal refine replaces.
echo "demo: colmap feature_extractor + matches_importer, then varcal refine on the stereo pairs" >&2
# colmap.db holds the same images and cameras (copied after import); colmap keeps them.
colmap feature_extractor --database_path "$out/colmap.db" --image_path "$out/images" \
  --SiftExtraction.use_gpu 0 >> "$out/colmap.log" 2>&1
colmap matches_importer --database_path "$out/colmap.db" --match_list_path "$out/pairs.txt" \
  --match_type pairs --SiftMatching.use_gpu 0 >> "$out/colmap.log" 2>&1
build/varcal refine --database_path "$out/colmap.db" --pairs_path "$out/pairs.txt" \
  --overwrite 1 --Trivedi.sigma_px 0.5 --report_path "$out/refine_report.csv"
echo "demo: results in $out (debug/ has an image of the matches of every pair)"
