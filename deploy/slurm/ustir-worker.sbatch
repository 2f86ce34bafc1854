#!/bin/bash
# ustir-worker as a Slurm job array: each array task is one worker that
# leases jobs from ustird, one at a time, on the task's CPUs.
#
#   USTIR_SERVER=head-node:50051 sbatch --array=1-8 deploy/slurm/ustir-worker.sbatch
#   USTIR_SERVER=... sbatch --array=1-8 --cpus-per-task=4 deploy/slurm/ustir-worker.sbatch --idle-exit 600
#
# Arguments after the script go to ustir-worker (--idle-exit SECONDS makes a
# pilot job that leaves when the queue is empty; --max-jobs N). The worker's
# name is slurm-<array job>_<task>@<node>, which `ustir-client workers` and
# `ustir-client show` print, so a job's worker is `scancel <array job>_<task>`.
# scancel sends SIGTERM first: the worker hands back a checkpoint of where
# its job is and leaves; a node that dies outright loses its lease after
# ustird's --lease-timeout and the job resumes from its last sample elsewhere.
# Environment: USTIR_SERVER (required), USTIR_WORKER (the binary, default
# ustir-worker on PATH), USTIR_TOKEN or --token-file, --tls-ca as for the client.
#SBATCH --job-name=ustir-worker
#SBATCH --cpus-per-task=2
#SBATCH --output=ustir-worker-%A_%a.log
set -euo pipefail
worker="${USTIR_WORKER:-ustir-worker}"
task="${SLURM_ARRAY_JOB_ID:-${SLURM_JOB_ID:-0}}_${SLURM_ARRAY_TASK_ID:-0}"
exec "$worker" --server "${USTIR_SERVER:?set USTIR_SERVER to the HOST:PORT of ustird}" \
  --name "slurm-${task}@$(hostname -s)" --threads "${SLURM_CPUS_PER_TASK:-1}" "$@"
