add_test(NAME cli_pipeline
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_pipeline_test.sh $<TARGET_FILE:fisherposer>
                 ${PROJECT_SOURCE_DIR}/tests/data)
set_tests_properties(cli_pipeline PROPERTIES LABELS integration TIMEOUT 600)
