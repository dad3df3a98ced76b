# renderer/ is four libraries so that code without GL stays testable without a context:
#   epivol_calibration  the lenticular calibration parser and interleave math (pure, no I/O:
#                 the wire protocol links it to check a calibration with the same messages)
#   epivol_core   rail math, quilt layout, image I/O, metrics (pure CPU)
#   epivol_scene  glTF loading and procedural scenes (pure CPU)
#   epivol_renderer  the headless GL context, residency and pipelines (the only GL code)
add_library(epivol_calibration STATIC src/calibration/Calibration.cpp)
target_include_directories(epivol_calibration PUBLIC include)
target_link_libraries(epivol_calibration PRIVATE nlohmann_json::nlohmann_json)

file(GLOB CORE_SOURCES CONFIGURE_DEPENDS src/core/*.cpp)
add_library(epivol_core STATIC ${CORE_SOURCES})
target_include_directories(epivol_core PUBLIC include)
target_include_directories(epivol_core PRIVATE /usr/include/stb)
target_link_libraries(epivol_core PUBLIC glm::glm epivol_calibration PRIVATE PkgConfig::STB OpenEXR::OpenEXR
                      nlohmann_json::nlohmann_json)

file(GLOB SCENE_SOURCES CONFIGURE_DEPENDS src/scene/*.cpp)
add_library(epivol_scene STATIC ${SCENE_SOURCES})
target_include_directories(epivol_scene PUBLIC include PRIVATE src /usr/include/stb)
target_link_libraries(epivol_scene PUBLIC epivol_core PRIVATE TinyGLTF::TinyGLTF tinygltf PkgConfig::STB
                      nlohmann_json::nlohmann_json)

file(GLOB GL_SOURCES CONFIGURE_DEPENDS src/gl/*.cpp src/pipelines/*.cpp src/epipolar/*.cpp src/*.cpp)
add_library(epivol_renderer STATIC ${GL_SOURCES})
target_include_directories(epivol_renderer PUBLIC include PRIVATE src)
target_link_libraries(epivol_renderer PUBLIC epivol_scene epivol_core
                      PRIVATE epivol_shaders PkgConfig::EPOXY spdlog::spdlog Threads::Threads)
