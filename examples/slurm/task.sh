#!/usr/bin/env bash
# One Slurm job of examples/slurm/submit.sh: task.sh RUN_ENV STEP, STEP one of
#   detect   corners of block SLURM_ARRAY_TASK_ID of the images into WORK/detect/shard_NNNN.db
#   prepare  (match) merge WORK/detect into the database; varcal shard into WORK/pairs
#   match    the pairs of WORK/pairs/pairs_NNNN.txt into WORK/match/shard_NNNN.db
#   refine   the same with varcal refine, into WORK/refine/shard_NNNN.db
#   merge    WORK/match (or WORK/refine) into the database
# A complete shard is left as it is (varcal skips it), so that a re-run task does no work twice.
#SBATCH --job-name=varcal
set -euo pipefail
# shellcheck disable=SC1090
source "$1"
step=$2
threads=(--num_threads "$cpus_per_task")
shard=$(printf '%04d' "${SLURM_ARRAY_TASK_ID:-0}")
pairs=()
[ -z "$pairs_path" ] || pairs=(--pairs_path "$pairs_path")
# detect takes only the --Harris.* options of the extra options.
harris=()
for ((i = 0; i < ${#extra_options[@]}; i++)); do
  option=${extra_options[i]}
  case "$option" in
    --Harris.*=*) harris+=("$option") ;;
    --Harris.*) harris+=("$option" "${extra_options[i + 1]}"); i=$((i + 1)) ;;
    --*=*) ;;
    --*) i=$((i + 1)) ;;
  esac
done
case "$step" in
  detect)
    "$varcal" detect --database_path "$database_path" --image_path "$image_path" \
      --shard_path "$work_path/detect/shard_$shard.db" --shard_index "${SLURM_ARRAY_TASK_ID:-0}" \
      --num_shards "$num_shards" "${threads[@]}" ${harris[@]+"${harris[@]}"} ;;
  prepare)
    if [ "$command" = match ]; then
      "$varcal" merge --database_path "$database_path" --input_path "$work_path/detect"
    fi
    "$varcal" shard --database_path "$database_path" ${pairs[@]+"${pairs[@]}"} --num_shards "$num_shards" \
      --output_path "$work_path/pairs" ;;
  match)
    "$varcal" match --database_path "$database_path" --image_path "$image_path" \
      --pairs_path "$work_path/pairs/pairs_$shard.txt" --shard_path "$work_path/match/shard_$shard.db" \
      "${threads[@]}" ${extra_options[@]+"${extra_options[@]}"} ;;
  refine)
    "$varcal" refine --database_path "$database_path" \
      --pairs_path "$work_path/pairs/pairs_$shard.txt" \
      --shard_path "$work_path/refine/shard_$shard.db" "${threads[@]}" ${extra_options[@]+"${extra_options[@]}"} ;;
  merge)
    "$varcal" merge --database_path "$database_path" --input_path "$work_path/$command" ;;
  *) echo "task.sh: error: unknown step $step" >&2; exit 2 ;;
esac
