# Option parsing shared by the offline CLI and the reference client, so both accept the same
# rail and output flags with the same messages.
add_library(epivol_cli_common STATIC common/CliOptions.cpp)
target_include_directories(epivol_cli_common PUBLIC common)
target_link_libraries(epivol_cli_common PUBLIC epivol_core epivol_scene epivol_protocol CLI11::CLI11)

# The offline CLI's sequence, assembly and render-farm logic (no GL, no sockets), a library so
# unit tests reach it.
add_library(epivol_offline STATIC offline/Sequence.cpp offline/Assemble.cpp offline/Farm.cpp
            offline/FrameWriter.cpp)
target_include_directories(epivol_offline PUBLIC offline)
target_link_libraries(epivol_offline PUBLIC epivol_cli_common epivol_core epivol_scene
                      nlohmann_json::nlohmann_json Threads::Threads PRIVATE spdlog::spdlog)

add_executable(epivol epivol_main.cpp)
target_link_libraries(epivol PRIVATE epivol_offline epivol_cli_common epivol_renderer epivol_core epivol_scene
                      nlohmann_json::nlohmann_json spdlog::spdlog)
target_link_libraries(epivol PRIVATE epivol_bench)

# epivol-client: the reference client of epivold. Its connection code (request/reply with
# retries and diagnostics) is a library so other tools can reuse it.
add_library(epivol_client_connection STATIC client/Connection.cpp)
target_include_directories(epivol_client_connection PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(epivol_client_connection PUBLIC epivol_protocol PRIVATE PkgConfig::ZMQ spdlog::spdlog)

add_executable(epivol-client epivol_client_main.cpp)
target_link_libraries(epivol-client PRIVATE epivol_client_connection epivol_cli_common epivol_core
                      epivol_protocol PkgConfig::ZMQ CLI11::CLI11 spdlog::spdlog)
