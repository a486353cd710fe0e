#!/usr/bin/env bash
# Submits varcal match (or refine) of a COLMAP project to Slurm as job arrays with dependencies:
#   match:  detect (array) -> merge corners + shard -> match (array) -> merge
#   refine: shard -> refine (array) -> merge
# Each task writes a shard database of its own under --work_path (no two processes write one
# SQLite file, which a network file system does not make safe); `varcal merge` brings them into
# the project's database in one transaction. Submitting again resumes: a task whose shard
# database is complete is not submitted again, and merging again gives the same database.
#
# examples/slurm/submit.sh --database_path DB --image_path DIR --work_path DIR
#     [--command match|refine] [--pairs_path FILE] [--num_shards 16] [--array_limit 0]
#     [--cpus_per_task 4] [--time 04:00:00] [--partition P] [--varcal build/varcal] [--wait 0]
#     [-- varcal options for detect and match or refine, e.g. --Trivedi.sigma_px 0.5]
#
# The database must hold the images and cameras (varcal import, or colmap feature_extractor);
# --work_path must be visible from every node. --array_limit K runs at most K tasks at once
# (sbatch --array=...%K; 0: no limit). --wait 1 returns when the last job ends, with its status.
# Logs: WORK/logs/<step>_<task>.out. --num_shards is the size of the arrays (Slurm's MaxArraySize,
# 1001 by default, bounds it).
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)

command=match database_path="" image_path="" work_path="" pairs_path=""
num_shards=16 array_limit=0 cpus_per_task=4 time_limit=04:00:00 partition="" wait=0
varcal=$here/../../build/varcal
usage() { sed -n '2,19p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//' >&2; exit 2; }
while [ $# -gt 0 ]; do
  case "$1" in
    --command) command=$2; shift 2 ;;
    --database_path) database_path=$2; shift 2 ;;
    --image_path) image_path=$2; shift 2 ;;
    --work_path) work_path=$2; shift 2 ;;
    --pairs_path) pairs_path=$2; shift 2 ;;
    --num_shards) num_shards=$2; shift 2 ;;
    --array_limit) array_limit=$2; shift 2 ;;
    --cpus_per_task) cpus_per_task=$2; shift 2 ;;
    --time) time_limit=$2; shift 2 ;;
    --partition) partition=$2; shift 2 ;;
    --varcal) varcal=$2; shift 2 ;;
    --wait) wait=$2; shift 2 ;;
    --) shift; break ;;
    -h|--help) usage ;;
    *) echo "submit.sh: error: unknown option $1 (see submit.sh -h)" >&2; exit 2 ;;
  esac
done
[ -n "$database_path" ] && [ -n "$work_path" ] || usage
[ "$command" = match ] || [ "$command" = refine ] ||
  { echo "submit.sh: error: --command is match or refine, not $command" >&2; exit 2; }
[ "$command" = refine ] || [ -n "$image_path" ] ||
  { echo "submit.sh: error: --command match needs --image_path" >&2; exit 2; }
[ -f "$database_path" ] ||
  { echo "submit.sh: error: no database $database_path (register the images first: varcal import)" >&2; exit 2; }
[ -x "$varcal" ] || { echo "submit.sh: error: $varcal is not executable (pass --varcal)" >&2; exit 2; }
command -v sbatch >/dev/null || { echo "submit.sh: error: sbatch is not on PATH" >&2; exit 2; }

abs() { (cd "$(dirname "$1")" && echo "$(pwd)/$(basename "$1")"); }
mkdir -p "$work_path/logs" "$work_path/detect" "$work_path/$command"
work_path=$(cd "$work_path" && pwd)
database_path=$(abs "$database_path")
[ -z "$image_path" ] || image_path=$(cd "$image_path" && pwd)
[ -z "$pairs_path" ] || pairs_path=$(abs "$pairs_path")
varcal=$(abs "$varcal")

# What every task reads (task.sh sources it).
{
  printf 'varcal=%q\ncommand=%q\ndatabase_path=%q\nimage_path=%q\n' \
    "$varcal" "$command" "$database_path" "$image_path"
  printf 'work_path=%q\npairs_path=%q\nnum_shards=%q\ncpus_per_task=%q\n' \
    "$work_path" "$pairs_path" "$num_shards" "$cpus_per_task"
  printf 'extra_options=('
  for option in "$@"; do printf '%q ' "$option"; done
  printf ')\n'
} > "$work_path/run.env"

common=(--parsable --kill-on-invalid-dep=yes --time="$time_limit" --cpus-per-task="$cpus_per_task")
[ -z "$partition" ] || common+=(--partition="$partition")

# The indices of the tasks of `step` whose shard database is missing, as sbatch --array wants.
missing_tasks() {
  local step=$1 list="" i
  for ((i = 0; i < num_shards; i++)); do
    [ -f "$(printf '%s/%s/shard_%04d.db' "$work_path" "$step" "$i")" ] || list+="${list:+,}$i"
  done
  echo "$list"
}

# sbatch for one step: an array over the missing tasks (nothing when none is missing) or one job.
# Prints the job id ("" when nothing was submitted).
submit() {
  local step=$1 dependency=$2 array=$3 last=$4
  local options=("${common[@]}" --job-name="varcal_$step")
  [ -z "$dependency" ] || options+=(--dependency="afterok:$dependency")
  if [ "$array" = 1 ]; then
    local tasks
    tasks=$(missing_tasks "$step")
    if [ -z "$tasks" ]; then
      echo "submit.sh: every $step shard is complete; not run again" >&2
      return 0
    fi
    echo "submit.sh: $step tasks $tasks" >&2
    [ "$array_limit" -gt 0 ] && tasks+="%$array_limit"
    options+=(--array="$tasks" --output="$work_path/logs/${step}_%a.out")
  else
    options+=(--output="$work_path/logs/$step.out")
  fi
  [ "$last" = 1 ] && [ "$wait" = 1 ] && options+=(--wait)
  sbatch "${options[@]}" "$here/task.sh" "$work_path/run.env" "$step"
}

if [ "$command" = match ]; then
  detect=$(submit detect "" 1 0)
  prepare=$(submit prepare "$detect" 0 0)
else
  prepare=$(submit prepare "" 0 0)
fi
work=$(submit "$command" "$prepare" 1 0)
merge=$(submit merge "${work:-$prepare}" 0 1)
echo "submit.sh: submitted ${detect:+detect $detect, }prepare $prepare, ${work:+$command $work, }merge $merge" >&2
