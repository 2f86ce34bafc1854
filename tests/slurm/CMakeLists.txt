# A real Slurm on this machine (munged, slurmctld, slurmd from Debian's
# slurm-wlm and munge), ustir-workers as a job array, one scancelled
# mid-run. Skipped, saying why (exit 77), where Slurm is not installed or
# the test does not run as root.
add_test(NAME slurm.workers_array_survives_scancel
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/slurm_e2e.sh $<TARGET_FILE:ustird> $<TARGET_FILE:ustir-client>
    $<TARGET_FILE:ustir-worker> ${PROJECT_SOURCE_DIR}/deploy/slurm/ustir-worker.sbatch)
set_tests_properties(slurm.workers_array_survives_scancel PROPERTIES
  LABELS slurm SKIP_RETURN_CODE 77 TIMEOUT 900 RUN_SERIAL TRUE)
