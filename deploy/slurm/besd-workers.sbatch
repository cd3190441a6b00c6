#!/bin/bash
# N exec workers against one besd server, as a Slurm job array: each array task runs
# `besd run`, which asks the server for trials and runs your command for each.
#
#   export BESD_SERVER=http://login1:8080 BESD_STUDY=demo BESD_SPEC=$PWD/study.json
#   export BESD_TOKEN=...            # if the server has one; it reaches the workers' environment only
#   sbatch --array=0-63 deploy/slurm/besd-workers.sbatch python3 train.py --lr {lr}
#
# The command after the script's name gets the trial as BESD_TRIAL, BESD_TAU, BESD_PARAMS (JSON)
# and BESD_PARAM_<NAME>, and {name}/{tau} placeholders in its arguments (`besd run --help`).
# Optional: BESD_SPEC (creates the study if missing), BESD_MAX_TRIALS (per worker),
# BESD_TIMEOUT (seconds per trial), BESD_BIN (the besd binary, default: besd on PATH).
# A cancelled or timed-out task gets SIGTERM: besd gives its trial back and kills the command.
# A requeued task has the same worker name, so it gets its live trials back first.
#SBATCH --job-name=besd-workers
#SBATCH --array=0-7
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=1
#SBATCH --output=besd-workers-%A_%a.out
set -euo pipefail

: "${BESD_SERVER:?set BESD_SERVER to the server URL, e.g. http://login1:8080}"
: "${BESD_STUDY:?set BESD_STUDY to the study name}"
[ "$#" -gt 0 ] || { echo "usage: sbatch besd-workers.sbatch COMMAND [ARGS...]" >&2; exit 2; }

args=(run --study "$BESD_STUDY" --worker "slurm-${SLURM_ARRAY_JOB_ID:-$SLURM_JOB_ID}-${SLURM_ARRAY_TASK_ID:-0}")
[ -n "${BESD_SPEC:-}" ] && args+=(--spec "$BESD_SPEC")
[ -n "${BESD_MAX_TRIALS:-}" ] && args+=(--max-trials "$BESD_MAX_TRIALS")
[ -n "${BESD_TIMEOUT:-}" ] && args+=(--timeout "$BESD_TIMEOUT")

# --server and --token come from BESD_SERVER and BESD_TOKEN: a token in the arguments would be
# visible to every user of the node.
exec "${BESD_BIN:-besd}" "${args[@]}" -- "$@"
