# ustir-worker: leases jobs from ustird and runs them on this machine's
# cores (a Slurm task, a Kubernetes pod, another shell on the same host).
add_executable(ustir-worker main.cc)
target_link_libraries(ustir-worker
  PRIVATE ustir::server CLI11::CLI11 ustir::warnings ustir::sanitizers)
install(TARGETS ustir-worker RUNTIME DESTINATION bin)
