# GLSL sources are plain files here; they are embedded into the binary at build time
# (nothing generated is committed). EPIVOL_SHADER_DIR at run time overrides them for development.
file(GLOB EPIVOL_SHADER_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.glsl)
set(EMBEDDED ${CMAKE_CURRENT_BINARY_DIR}/embedded_shaders.cpp)
add_custom_command(
  OUTPUT ${EMBEDDED}
  COMMAND ${CMAKE_COMMAND} -DOUT=${EMBEDDED} -DSRC_DIR=${CMAKE_CURRENT_SOURCE_DIR}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed.cmake
  DEPENDS ${EPIVOL_SHADER_FILES} ${CMAKE_CURRENT_SOURCE_DIR}/embed.cmake
  COMMENT "Embedding GLSL shaders")
add_library(epivol_shaders STATIC ${EMBEDDED} shader_sources.cpp)
target_include_directories(epivol_shaders PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
