file(GLOB PROTOCOL_SOURCES CONFIGURE_DEPENDS src/*.cpp)
add_library(epivol_protocol STATIC ${PROTOCOL_SOURCES})
target_include_directories(epivol_protocol PUBLIC include)
# epivol_calibration: a native render's calibration is checked by the renderer's own parser (pure
# code, no I/O), so the wire and the CLI report a bad calibration in the same words.
target_link_libraries(epivol_protocol PUBLIC nlohmann_json::nlohmann_json epivol_calibration)

# libFuzzer target (run it with scripts/fuzz-protocol.sh). It compiles the sources itself, so the
# library every other target links stays free of sanitizer instrumentation.
if(EPIVOL_FUZZ)
  if(CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    set(calibration_source ${PROJECT_SOURCE_DIR}/renderer/src/calibration/Calibration.cpp)
    add_executable(protocol_fuzzer fuzz/decode_fuzzer.cpp ${PROTOCOL_SOURCES} ${calibration_source})
    target_include_directories(protocol_fuzzer PRIVATE include ${PROJECT_SOURCE_DIR}/renderer/include)
    target_link_libraries(protocol_fuzzer PRIVATE nlohmann_json::nlohmann_json)
    # UBSan must abort, not print and carry on, or libFuzzer never sees the finding.
    set(fuzz_flags -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all
        -fno-omit-frame-pointer)
    target_compile_options(protocol_fuzzer PRIVATE ${fuzz_flags})
    target_link_options(protocol_fuzzer PRIVATE ${fuzz_flags})
  else()
    message(WARNING "EPIVOL_FUZZ needs clang for libFuzzer; protocol_fuzzer is not built with "
                    "${CMAKE_CXX_COMPILER_ID} (configure with CC=clang-14 CXX=clang++-14)")
  endif()
endif()
