# Stress tests (label stress, not run under sanitizers): each module registers its own
# executables in tests/stress/stress_<module>.cmake.
file(GLOB vibro_stress_parts ${CMAKE_CURRENT_SOURCE_DIR}/stress_*.cmake)
list(SORT vibro_stress_parts)
foreach(part ${vibro_stress_parts})
  include(${part})
endforeach()
