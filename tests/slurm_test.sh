#!/usr/bin/env bash
# End to end on a real one-node Slurm cluster: examples/slurm/submit.sh runs varcal match of
# opencv-doc's 26 stereo images (325 pairs) as detect, match and merge job arrays over 4 shards,
# and the merged database must equal one process's `varcal match` row for row (keypoints, matches,
# two-view geometries, covariances). Submitting again must run no detect or match task and leave
# the same database. Then `--command refine` (shard, refine array, merge) of the same pairs must
# equal one process's `varcal refine`. Starts munged, slurmctld and slurmd as root with everything in a temporary
# folder (its own munge key and socket, ports 16817-16818) and stops them by their recorded
# process ids. Exits 77 (skipped) when not root or when slurm-wlm, munge, sqlite3 or opencv-doc
# are missing.
#
# tests/slurm_test.sh BUILD/varcal
set -euo pipefail
varcal=$(cd "$(dirname "$1")" && pwd)/$(basename "$1")
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
data=/usr/share/doc/opencv-doc/examples/data
skip() { echo "slurm_test: skipped: $*"; exit 77; }
[ "$(id -u)" -eq 0 ] || skip "needs root to run munged, slurmctld and slurmd"
for program in munged slurmctld slurmd sbatch squeue sqlite3; do
  command -v "$program" >/dev/null ||
    skip "$program is missing (apt-get install slurm-wlm munge sqlite3; tests/run.sh does)"
done
[ -f "$data/left01.jpg" ] || skip "opencv-doc's sample images are not installed"

tmp=$(mktemp -d /tmp/varcal_slurm_test.XXXXXX)
pids=()
stop() {
  local pid
  for ((i = ${#pids[@]} - 1; i >= 0; i--)); do
    pid=${pids[i]}
    kill "$pid" 2>/dev/null || true
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -9 "$pid" 2>/dev/null || true
  done
}
trap stop EXIT

# --- the cluster ---
host=$(hostname -s)
mkdir -p "$tmp/munge" "$tmp/state" "$tmp/spool"
chmod 700 "$tmp/munge"
head -c 1024 /dev/urandom > "$tmp/munge/munge.key"
chmod 400 "$tmp/munge/munge.key"
munged -F -f --socket="$tmp/munge/munge.socket" --key-file="$tmp/munge/munge.key" \
  --log-file="$tmp/munge/munged.log" --pid-file="$tmp/munge/munged.pid" \
  --seed-file="$tmp/munge/munged.seed" >"$tmp/munged.out" 2>&1 &
pids+=($!)
cat >"$tmp/slurm.conf" <<CONF
ClusterName=varcaltest
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$tmp/munge/munge.socket
CredType=cred/munge
SlurmctldPort=16817
SlurmdPort=16818
StateSaveLocation=$tmp/state
SlurmdSpoolDir=$tmp/spool
SlurmctldPidFile=$tmp/slurmctld.pid
SlurmdPidFile=$tmp/slurmd.pid
SlurmctldLogFile=$tmp/slurmctld.log
SlurmdLogFile=$tmp/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
ReturnToService=2
NodeName=$host CPUs=$(nproc) State=UNKNOWN
PartitionName=test Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF=$tmp/slurm.conf
for _ in $(seq 50); do [ -S "$tmp/munge/munge.socket" ] && break; sleep 0.1; done
slurmctld -D -i >"$tmp/slurmctld.out" 2>&1 &
pids+=($!)
sleep 1
slurmd -D -N "$host" >"$tmp/slurmd.out" 2>&1 &
pids+=($!)
for _ in $(seq 100); do
  sinfo -h -o %t 2>/dev/null | grep -q idle && break
  sleep 0.2
done
sinfo -h -o %t | grep -q idle || { tail "$tmp"/*.log "$tmp"/*.out; echo "slurm_test: the node did not come up" >&2; exit 1; }

# --- the project: 26 images, one camera per side (as examples/demo.sh) ---
mkdir -p "$tmp/images/L" "$tmp/images/R"
for k in 01 02 03 04 05 06 07 08 09 11 12 13 14; do
  cp "$data/left$k.jpg" "$tmp/images/L/"
  cp "$data/right$k.jpg" "$tmp/images/R/"
done
{
  echo "camera L OPENCV 640 480 536.453 536.405 342.867 236.043 -0.278667 0.0672518 0.00182268 -0.000343755"
  echo "camera R OPENCV 640 480 542.251 541.518 328.813 247.491 -0.277692 0.0886087 -0.000564297 0.00128762"
  for k in 01 02 03 04 05 06 07 08 09 11 12 13 14; do echo "image L/left$k.jpg L"; done
  for k in 01 02 03 04 05 06 07 08 09 11 12 13 14; do echo "image R/right$k.jpg R"; done
} >"$tmp/cameras.txt"
"$varcal" import --format list --input_path "$tmp/cameras.txt" --image_path "$tmp/images" \
  --database_path "$tmp/project.db" >/dev/null
cp "$tmp/project.db" "$tmp/single.db"
options=(--Trivedi.sigma_px 0.5)

# One process.
start=$(date +%s)
"$varcal" match --database_path "$tmp/single.db" --image_path "$tmp/images" "${options[@]}" \
  --num_threads 2 >"$tmp/single.out" 2>/dev/null
echo "slurm_test: one process: $(head -1 "$tmp/single.out") ($(($(date +%s) - start)) s)"

# The cluster: 4 shards, at most 2 tasks at once, 1 cpu each.
submit() {
  "$root/examples/slurm/submit.sh" --varcal "$varcal" --database_path "$tmp/project.db" \
    --image_path "$tmp/images" --work_path "$tmp/work" --num_shards 4 --array_limit 2 \
    --cpus_per_task 1 --time 10 --wait 1 -- "${options[@]}"
}
start=$(date +%s)
if ! submit 2>"$tmp/submit1.err"; then
  cat "$tmp/submit1.err" "$tmp"/work/logs/*.out >&2 || true
  echo "slurm_test: FAILED: the Slurm run failed" >&2
  exit 1
fi
echo "slurm_test: Slurm: $(cat "$tmp/work/logs/merge.out" | head -1) ($(($(date +%s) - start)) s)"
cat "$tmp/work/logs/prepare.out"

failures=0
compare() {
  local table
  for table in keypoints matches two_view_geometries varcal_two_view_covariances; do
    local a b
    a=$(sqlite3 -readonly "$tmp/single.db" ".mode quote" "SELECT * FROM $table ORDER BY 1")
    b=$(sqlite3 -readonly "$tmp/project.db" ".mode quote" "SELECT * FROM $table ORDER BY 1")
    if [ -n "$a" ] && [ "$a" = "$b" ]; then
      echo "slurm_test: $1: $table: $(echo "$b" | wc -l) rows, the same as one process's"
    else
      echo "slurm_test: FAILED: $1: $table differs from one process's ($(echo "$a" | wc -l) against $(echo "$b" | wc -l) rows)" >&2
      failures=$((failures + 1))
    fi
  done
}
compare "after the first run"
grep -q "^submit.sh: detect tasks 0,1,2,3$" "$tmp/submit1.err" ||
  { echo "slurm_test: FAILED: the first run did not submit detect tasks 0-3" >&2; failures=$((failures + 1)); }

# Submitted again: every shard is complete, so no detect or match task runs; the merges run again.
submit 2>"$tmp/submit2.err"
for step in detect match; do
  grep -q "every $step shard is complete; not run again" "$tmp/submit2.err" ||
    { echo "slurm_test: FAILED: the second run submitted $step tasks" >&2; failures=$((failures + 1)); }
done
compare "after submitting again"

# varcal refine of the matched pairs (replacing their geometries) as shards, against one process.
"$varcal" refine --database_path "$tmp/single.db" --overwrite 1 --backup 0 "${options[@]}" \
  --num_threads 2 >/dev/null 2>&1
if ! "$root/examples/slurm/submit.sh" --command refine --varcal "$varcal" \
  --database_path "$tmp/project.db" --work_path "$tmp/work_refine" --num_shards 4 \
  --cpus_per_task 1 --time 10 --wait 1 -- --overwrite 1 "${options[@]}" 2>"$tmp/submit3.err"; then
  cat "$tmp/submit3.err" "$tmp"/work_refine/logs/*.out >&2 || true
  echo "slurm_test: FAILED: the Slurm run of refine failed" >&2
  failures=$((failures + 1))
fi
compare "after refine"
[ "$failures" -eq 0 ] || { echo "slurm_test: the run is kept in $tmp" >&2; exit 1; }
echo "slurm_test: passed"
stop
trap - EXIT
rm -rf "$tmp"
