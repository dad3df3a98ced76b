# Option parsing shared by the offline CLI and the reference client, so both accept the same
# rail and output flags with the same messages.
add_library(epivol_cli_common STATIC common/CliOptions.cpp)
target_include_directories(epivol_cli_common PUBLIC common)
target_link_libraries(epivol_cli_common PUBLIC epivol_core epivol_scene CLI11::CLI11)

add_executable(epivol epivol_main.cpp)
target_link_libraries(epivol PRIVATE epivol_cli_common epivol_renderer epivol_core epivol_scene
                      nlohmann_json::nlohmann_json spdlog::spdlog)
target_link_libraries(epivol PRIVATE epivol_bench)
