# Every numeric scene key at the ends of its range, through the vibro executable (included by
# tests/stress/CMakeLists.txt). One case per section, so that ctest -j runs them side by side.
if(TARGET vibro)
  vibro_test_exe(stress_scene_keys ${CMAKE_CURRENT_LIST_DIR}/stress_scene_keys.c)
  target_link_libraries(stress_scene_keys PRIVATE vb_io)
  foreach(s run cg dem theory output render)
    add_test(NAME stress_scene_keys.${s} COMMAND stress_scene_keys $<TARGET_FILE:vibro> ${s})
    set_tests_properties(stress_scene_keys.${s} PROPERTIES LABELS stress TIMEOUT 1800)
  endforeach()
endif()
