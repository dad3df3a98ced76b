file(GLOB PROTOCOL_SOURCES CONFIGURE_DEPENDS src/*.cpp)
add_library(epivol_protocol STATIC ${PROTOCOL_SOURCES})
target_include_directories(epivol_protocol PUBLIC include)
target_link_libraries(epivol_protocol PUBLIC nlohmann_json::nlohmann_json)

# libFuzzer target (run it with scripts/fuzz-protocol.sh). It compiles the sources itself, so the
# library every other target links stays free of sanitizer instrumentation.
if(EPIVOL_FUZZ)
  if(CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    add_executable(protocol_fuzzer fuzz/decode_fuzzer.cpp ${PROTOCOL_SOURCES})
    target_include_directories(protocol_fuzzer PRIVATE include)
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
