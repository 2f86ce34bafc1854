ustir_add_test(arch_tests SOURCES include_rules_test.cc doc_links_test.cc LABELS unit)
target_compile_definitions(arch_tests PRIVATE USTIR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
