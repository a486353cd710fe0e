#!/usr/bin/env bash
# The calibration of a real stereo rig fused from 95 of its pairs: EuRoC V1_01 (../shared/data,
# skipped when absent), OPENCV cameras from sensor.yaml, against the reference extrinsic from the
# two T_BS (Kalibr). varcal import -> varcal match -> varcal rig: the information sum of the 95
# pairs, and the same estimate with a systematic error added to its reported covariance.
#
# Why the systematic error: the platform hardly moves, so the 95 pairs see one scene, and that
# scene is close to the degenerate case (COLMAP's own verification calls every pair
# planar-or-panoramic): a vertical offset of camera 2 and a rotation about x almost cancel for
# points about 2 m away. The lens model of sensor.yaml leaves systematic epipolar residuals in the
# image corners (at the reference pose: mean -0.22 px, rms 0.76 px beyond a radius of 320 px,
# against rms 0.18 px within 150 px), and they push every pair along that weak direction alike.
# The per-pair estimates then move with the corner population: over 8 detector set-ups (Harris
# scales, corner counts, border margins, COLMAP's SIFT keypoints, the central 250 px only) the
# medians spread by 0.12 deg (rotation about x), 0.09 deg (about y) and 2.3 deg (direction), which
# no number of pairs of the same scene averages out. That spread, rounded up (0.12 deg per
# rotation component, 2.5 deg on the direction), is the systematic error stated here.
#
# The physical model of that error is the lens model's own uncertainty: the third run refines a
# copy of the database with --ImageReader.camera_params_std (0.5 px on the focal lengths and the
# principal point, 0.001 on k1 and k2, 0.0001 on p1 and p2, the size of the corner residuals
# above; EuRoC publishes no uncertainty for its intrinsics), so that every pair's covariance holds
# the first-order effect of the intrinsics, which `varcal rig` adds to the fused covariance
# without averaging it over the pairs (all of them share it).
#
# The fourth run assumes nothing: it measures that error on the pairs themselves. `varcal refine
# --Trivedi.covariance_scaling empirical` runs `varcal check`'s tests on the fresh estimates; the
# spatial halves (each pair's inliers split into left and right of the image, and into top and
# bottom) disagree by 3.8 times their covariance where random halves agree, and that factor goes
# into every pair's covariance as the cameras' share, which `varcal rig` does not average either.
#
# Usage: examples/euroc_rig.sh [output folder (default out/euroc_rig)]; VARCAL=path/to/varcal to
# use another build than build/varcal.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
data=${VARCAL_SHARED_DATA:-$(pwd)/../shared/data}/euroc_v1_01_stereo
out=${1:-out/euroc_rig}
varcal=${VARCAL:-build/varcal}

if [ ! -d "$data" ]; then
  echo "euroc_rig: $data is absent; skipping"
  exit 0
fi
if [ ! -x "$varcal" ]; then
  echo "euroc_rig: $varcal not found; build first (examples/demo.sh or tests/run.sh)" >&2
  exit 1
fi

rm -rf "$out"
mkdir -p "$out"
"$varcal" import --format euroc --input_path "$data" --database_path "$out/database.db" \
  --pairs_path "$out/pairs.txt" --reference_path "$out/reference.json"
# The first round searches a disparity window symmetric in y (camera 2 to the right: x2 - x1 in
# [-125, 15] px); the guided round then searches the epipolar band of the first estimate.
"$varcal" match --database_path "$out/database.db" --image_path "$data" \
  --pairs_path "$out/pairs.txt" --Matching.max_disparity_x_px 70 \
  --Matching.disparity_offset_x_px -55 --Matching.max_disparity_y_px 20 --Trivedi.sigma_px 0.3 \
  --report_path "$out/match_report.csv"

echo "== varcal check: split halves of the 95 pairs (stereo pairs only: no triplets)"
"$varcal" check --database_path "$out/database.db" --output_path "$out/check" 2> "$out/check.log"

# The reference cam1_from_cam0 and the baseline length from reference.json.
reference=$(tr -d ' \n' < "$out/reference.json")
field() { echo "$reference" | grep -o "\"$1\":[^]}]*" | head -1 | sed 's/^[^:]*:\[*//'; }
qvec=$(field qvec)
tvec=$(field tvec)
baseline=$(field baseline_m)

rig() {
  "$varcal" rig --database_path "$out/database.db" --pairs_path "$out/pairs.txt" \
    --output_path "$1" --baseline_m "$baseline" --reference_qvec "$qvec" --reference_tvec "$tvec" \
    "${@:2}" 2> "$1.log"
}
mkdir -p "$out/rig_statistical" "$out/rig"
echo
echo "== information sum of the 95 pairs, statistical covariance only"
rig "$out/rig_statistical"
echo
echo "== the same with the systematic error (0.12 deg per rotation component, 2.5 deg direction)"
rig "$out/rig" --Rig.systematic_rotation_std_deg 0.12 --Rig.systematic_direction_std_deg 2.5
echo
echo "== the statistical covariance with the intrinsics' uncertainty instead of a systematic error"
cp "$out/database.db" "$out/intrinsics.db"
"$varcal" refine --database_path "$out/intrinsics.db" --overwrite 1 --backup 0 \
  --Trivedi.sigma_px 0.3 --ImageReader.camera_params_std 0.5,0.5,0.5,0.5,0.001,0.001,0.0001,0.0001 \
  > "$out/intrinsics_refine.log" 2>&1
mkdir -p "$out/rig_intrinsics"
"$varcal" rig --database_path "$out/intrinsics.db" --pairs_path "$out/pairs.txt" \
  --output_path "$out/rig_intrinsics" --baseline_m "$baseline" --reference_qvec "$qvec" \
  --reference_tvec "$tvec" 2> "$out/rig_intrinsics.log"
echo
echo "== the statistical covariance scaled by the factor the pairs' own spatial halves call for"
cp "$out/database.db" "$out/empirical.db"
"$varcal" refine --database_path "$out/empirical.db" --overwrite 1 --backup 0 \
  --Trivedi.sigma_px 0.3 --Trivedi.covariance_scaling empirical > "$out/empirical_refine.log" 2>&1
grep "empirical variance factor" "$out/empirical_refine.log" || true
mkdir -p "$out/rig_empirical"
"$varcal" rig --database_path "$out/empirical.db" --pairs_path "$out/pairs.txt" \
  --output_path "$out/rig_empirical" --baseline_m "$baseline" --reference_qvec "$qvec" \
  --reference_tvec "$tvec" 2> "$out/rig_empirical.log"
echo
echo "euroc_rig: results in $out/rig (calibration.json, trajectory.csv, trajectory.png, rig_config.json)"
