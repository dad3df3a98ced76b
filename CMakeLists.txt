cmake_minimum_required(VERSION 3.25)
project(epivol VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "" FORCE)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

option(EPIVOL_PREVIEW "Build the optional GLFW preview window in epivol-client" OFF)
option(EPIVOL_FUZZ "Build libFuzzer targets (needs clang)" OFF)
option(EPIVOL_TESTS "Build the test suite" ON)

find_package(PkgConfig REQUIRED)
pkg_check_modules(EPOXY REQUIRED IMPORTED_TARGET epoxy)
pkg_check_modules(STB REQUIRED IMPORTED_TARGET stb)
pkg_check_modules(ZMQ REQUIRED IMPORTED_TARGET libzmq)
find_package(glm REQUIRED)
find_package(TinyGLTF REQUIRED)
# Debian's libimath-dev lists the PyImath target without its library (that is python3-imath),
# and CMake's generated check then prints a STATUS message that reads like an error. OpenEXR
# needs only the C++ Imath, so STATUS output is muted while it is found; failures still show.
set(EPIVOL_SAVED_LOG_LEVEL "${CMAKE_MESSAGE_LOG_LEVEL}")
set(CMAKE_MESSAGE_LOG_LEVEL NOTICE)
find_package(OpenEXR 3 REQUIRED)
set(CMAKE_MESSAGE_LOG_LEVEL "${EPIVOL_SAVED_LOG_LEVEL}")
message(STATUS "OpenEXR ${OpenEXR_VERSION}")
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(spdlog REQUIRED)
find_package(Threads REQUIRED)

add_compile_options(-Wall -Wextra -Wno-missing-field-initializers)

add_subdirectory(protocol)
add_subdirectory(shaders)
add_subdirectory(renderer)
add_subdirectory(bench)
add_subdirectory(server)
add_subdirectory(clients)

if(EPIVOL_TESTS)
  find_package(GTest REQUIRED)
  enable_testing()
  add_subdirectory(tests)
endif()
