#!/usr/bin/env bash
# Roll, pitch and heading of a sea sequence with `varcal horizon`: the 466 infrared sea frames of
# ../shared/data/horizon_infml_hdd_sea (384x288, no calibration: a pinhole of 30 degrees assumed,
# errors measured in line space against the frames' ground-truth lines), through the Kalman filter
# in time order. Writes horizon.csv, horizon.png (the angles against time with 1-sigma bands),
# overlays of the first 20 frames (gradient extrema, inliers, horizon, search band) and every frame
# stabilised to the first frame's attitude, then the line errors with and without the filter.
#
# Usage: examples/horizon.sh [output folder (default out/horizon)]; VARCAL=path/to/varcal to use
# another build than build/varcal; VARCAL_SHARED_DATA=path/to/shared/data (default ../shared/data).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
out=${1:-out/horizon}
varcal=${VARCAL:-build/varcal}
data=${VARCAL_SHARED_DATA:-../shared/data}/horizon_infml_hdd_sea
if [ ! -d "$data/images" ]; then
  echo "horizon.sh: $data not found (set VARCAL_SHARED_DATA to the shared data folder)" >&2
  exit 2
fi
rm -rf "$out"
mkdir -p "$out/first20"
# Frame times from the names (YYYY-MM-DD-HH-MM-SS.png), seconds from the first.
python3 - "$data/images" "$out/times.csv" <<'PY'
import datetime, os, sys
names = sorted(n for n in os.listdir(sys.argv[1]) if n.endswith('.png'))
t0 = None
with open(sys.argv[2], 'w') as f:
    f.write('image,time\n')
    for n in names:
        t = datetime.datetime.strptime(n[:-4], '%Y-%m-%d-%H-%M-%S')
        t0 = t0 or t
        f.write('%s,%.1f\n' % (n, (t - t0).total_seconds()))
PY
for f in $(ls "$data/images" | head -20); do cp "$data/images/$f" "$out/first20/"; done
"$varcal" horizon --image_path "$out/first20" --output_path "$out/first20_result" \
  --times_path "$out/times.csv" --Horizon.fov_deg 30 --debug_path "$out/overlays"
"$varcal" horizon --image_path "$data/images" --output_path "$out" --times_path "$out/times.csv" \
  --Horizon.fov_deg 30 --stabilized_path "$out/stabilized"
python3 - "$data/horizon_ground_truth.jsonl" "$out/horizon.csv" <<'PY'
import csv, json, math, sys
truth = {}
for line in open(sys.argv[1]):
    j = json.loads(line)
    xs = [x + 0.5 for x in j['x_coordinate']]; ys = [y + 0.5 for y in j['y_coordinate']]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    b = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)
    truth[j['raw_file'].split('/')[-1]] = (my - b * mx, my - b * mx + b * 384)
rows = list(csv.DictReader(open(sys.argv[2])))
for prefix, label in (('', 'images  '), ('filtered_', 'filtered')):
    angles, positions = [], []
    for r in rows:
        y0, y1 = float(r[prefix + 'line_y0']), float(r[prefix + 'line_y1'])
        g0, g1 = truth[r['image']]
        if math.isnan(y0) or math.isnan(y1):
            angles.append(90); positions.append(288); continue
        angles.append(abs(math.degrees(math.atan2(y1 - y0, 384) - math.atan2(g1 - g0, 384))))
        d0, d1 = y0 - g0, y1 - g1
        positions.append(0.5 * abs(d0 + d1) if d0 * d1 >= 0 else
                         0.5 * (d0 * d0 + d1 * d1) / (abs(d0) + abs(d1)))
    within = sum(a <= 1 and p <= 3 for a, p in zip(angles, positions)) / len(rows)
    print('%s: median angle error %.3f deg, median position error %.2f px, %.1f %% within 1 deg '
          'and 3 px' % (label, sorted(angles)[len(rows) // 2], sorted(positions)[len(rows) // 2],
                        100 * within))
PY
echo "plot: $out/horizon.png, overlays: $out/overlays, stabilised frames: $out/stabilized"
