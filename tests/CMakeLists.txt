# Each test file is its own executable so one broken area never hides another:
#   tests/unit/*_test.cpp     no GL, run anywhere
#   tests/gl/*_GLTest.cpp     need a context (llvmpipe through EGL in CI), small images
#   tests/e2e/*_e2e.cpp       the real daemon on loopback with separate client processes
set(EPIVOL_SHARED_DIR ${CMAKE_SOURCE_DIR}/../shared CACHE PATH "shared/ with real scenes")
set(EPIVOL_TEST_DATA ${CMAKE_CURRENT_SOURCE_DIR}/data)
include(GoogleTest)

function(epivol_add_test_dir dir pattern label)
  file(GLOB files CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/${pattern})
  foreach(f ${files})
    get_filename_component(name ${f} NAME_WE)
    add_executable(${name} ${f})
    target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
    target_link_libraries(${name} PRIVATE epivol_test_deps GTest::gtest_main GTest::gmock)
    target_compile_definitions(${name} PRIVATE
      EPIVOL_SHARED_DIR="${EPIVOL_SHARED_DIR}" EPIVOL_TEST_DATA="${EPIVOL_TEST_DATA}"
      EPIVOL_BIN_DIR="${CMAKE_BINARY_DIR}/bin" EPIVOL_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
    gtest_discover_tests(${name} PROPERTIES LABELS ${label} DISCOVERY_TIMEOUT 60)
  endforeach()
endfunction()

add_library(epivol_test_deps INTERFACE)
target_link_libraries(epivol_test_deps INTERFACE epivol_bench epivol_renderer epivol_scene epivol_core)
if(TARGET epivol_protocol)
  target_link_libraries(epivol_test_deps INTERFACE epivol_protocol)
endif()
if(TARGET epivol_offline)
  target_link_libraries(epivol_test_deps INTERFACE epivol_offline)
endif()

epivol_add_test_dir(unit "*_test.cpp" unit)
# Pure CPU parts of the renderer that are not its public API (no GL in them).
target_include_directories(hierarchical_test PRIVATE ${CMAKE_SOURCE_DIR}/renderer/src)
target_include_directories(specular_splits_test PRIVATE ${CMAKE_SOURCE_DIR}/renderer/src)
target_include_directories(thin_geometry_test PRIVATE ${CMAKE_SOURCE_DIR}/renderer/src)
target_include_directories(procedural_test PRIVATE ${CMAKE_SOURCE_DIR}/renderer/src)
target_include_directories(software_lanes_test PRIVATE ${CMAKE_SOURCE_DIR}/renderer/src)
epivol_add_test_dir(gl "*_GLTest.cpp" gl)
# The context test reads the process's threads as the context does (gl::processThreads).
target_include_directories(context_GLTest PRIVATE ${CMAKE_SOURCE_DIR}/renderer/src)
epivol_add_test_dir(e2e "*_e2e.cpp" e2e)

# The end-to-end tests drive the real daemon over ZeroMQ (tests/e2e/DaemonFixture.h) and run the
# daemon and client binaries, so they link libzmq and are built after both.
if(TARGET epivold AND TARGET epivol-client)
  file(GLOB e2e_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/e2e/*_e2e.cpp)
  foreach(f ${e2e_tests})
    get_filename_component(name ${f} NAME_WE)
    target_link_libraries(${name} PRIVATE PkgConfig::ZMQ)
    add_dependencies(${name} epivold epivol-client)
  endforeach()
endif()

# A real single-node Slurm on localhost runs the job `epivol farm slurm` writes (4-task array +
# assemble) and the assembled quilt must equal a single-process one; it skips (exit 77) only
# where slurm-wlm/munge are not installed or the test does not run as root.
if(TARGET epivol)
  add_test(NAME slurm_e2e COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/slurm/slurm_e2e.sh $<TARGET_FILE:epivol>)
  set_tests_properties(slurm_e2e PROPERTIES LABELS e2e SKIP_RETURN_CODE 77 TIMEOUT 240 RUN_SERIAL TRUE)
endif()

# deploy/kubernetes/ checked without a cluster (YAML, object shapes, the Indexed Job's ranges).
find_program(EPIVOL_PYTHON3 python3)
if(EPIVOL_PYTHON3)
  add_test(NAME k8s_manifests COMMAND ${EPIVOL_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/deploy/k8s_manifests_test.py)
  set_tests_properties(k8s_manifests PROPERTIES LABELS unit SKIP_RETURN_CODE 77 TIMEOUT 60)
endif()
