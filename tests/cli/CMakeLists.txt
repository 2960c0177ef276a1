# Command-line tests (label cli): each case runs vibro in a fresh temporary directory.
foreach(c version usage help_topics bad_scene bad_set syntax_error print_scene no_overwrite json_summary sigint_movie two_engine_movie)
  add_test(NAME cli.${c} COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh $<TARGET_FILE:vibro> ${c})
  set_tests_properties(cli.${c} PROPERTIES LABELS "cli;unit" TIMEOUT 300)
endforeach()
