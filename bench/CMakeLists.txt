# Timing and quality evaluation shared by `epivol render --reference` and `epivol bench`.
add_library(epivol_bench STATIC Evaluation.cpp Bench.cpp Svg.cpp)
target_include_directories(epivol_bench PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(epivol_bench PUBLIC epivol_renderer epivol_core epivol_scene nlohmann_json::nlohmann_json)
