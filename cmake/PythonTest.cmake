# ustir_add_python_test(NAME dir ENVIRONMENT "K=V;...") registers the
# unittest suite in dir/tests (Python's unittest, discovered) with Debian's
# interpreter, where its python3-grpcio is (not a pyenv shim on PATH), as
# an e2e test. USTIR_E2E_UNOPTIMIZED=1 in a Debug build: the suites skip
# their daemon tests there, as the C++ e2e suite does.
function(ustir_add_python_test name dir)
  cmake_parse_arguments(T "" "" "ENVIRONMENT" ${ARGN})
  find_program(USTIR_DEBIAN_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
  if(NOT USTIR_DEBIAN_PYTHON3)
    find_program(USTIR_DEBIAN_PYTHON3 python3 REQUIRED)
  endif()
  add_test(NAME ${name} COMMAND ${USTIR_DEBIAN_PYTHON3} -m unittest discover -s ${dir}/tests -v)
  set_tests_properties(${name} PROPERTIES
    LABELS e2e
    TIMEOUT 600
    ENVIRONMENT "${T_ENVIRONMENT};USTIRD=$<TARGET_FILE:ustird>;USTIR_E2E_UNOPTIMIZED=$<IF:$<CONFIG:Debug>,1,0>")
endfunction()
