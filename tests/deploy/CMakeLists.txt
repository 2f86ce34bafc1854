# deploy/k8s checked for structure (selectors, ports, probes, volumes,
# Secrets) and against the binaries' --help (every flag exists).
find_program(USTIR_DEBIAN_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
add_test(NAME deploy.k8s_manifests
  COMMAND ${USTIR_DEBIAN_PYTHON3} -m unittest discover -s ${CMAKE_CURRENT_SOURCE_DIR} -p "test_*.py" -v)
set_tests_properties(deploy.k8s_manifests PROPERTIES
  LABELS unit
  ENVIRONMENT "USTIRD=$<TARGET_FILE:ustird>;USTIR_WORKER=$<TARGET_FILE:ustir-worker>;K8S_DIR=${PROJECT_SOURCE_DIR}/deploy/k8s")
