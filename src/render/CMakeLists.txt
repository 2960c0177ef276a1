# vb_render: OSMesa context, GLSL programs, colour maps, layouts, text, PNG and MP4 writers.
# Reads vb_frame (vb_core); never links the simulation engines.

# Shaders are embedded into the library at build time: shaders/*.glsl -> shaders_embedded.c.
set(VB_SHADER_FILES
  ${PROJECT_SOURCE_DIR}/shaders/sphere.vert.glsl
  ${PROJECT_SOURCE_DIR}/shaders/sphere.frag.glsl
  ${PROJECT_SOURCE_DIR}/shaders/flat.vert.glsl
  ${PROJECT_SOURCE_DIR}/shaders/flat.frag.glsl)
set(VB_SHADER_C ${CMAKE_CURRENT_BINARY_DIR}/shaders_embedded.c)
add_custom_command(
  OUTPUT ${VB_SHADER_C}
  COMMAND ${CMAKE_COMMAND} -DOUT=${VB_SHADER_C} "-DFILES=${VB_SHADER_FILES}"
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_shaders.cmake
  DEPENDS ${VB_SHADER_FILES} ${CMAKE_CURRENT_SOURCE_DIR}/embed_shaders.cmake
  COMMENT "Embedding GLSL shaders"
  VERBATIM)

add_library(vb_render STATIC
  gl_osmesa.c gl_api.c render.c colour.c text.c png_io.c mp4.c writer.c ${VB_SHADER_C})
target_include_directories(vb_render PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                     PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
# The font: the build's system copy, or the copy `cmake --install` puts in <datadir>/vibro/fonts,
# found at run time relative to the binary or the shared library (the prefix may be moved).
file(RELATIVE_PATH VIBRO_FONT_REL_BIN /p/${CMAKE_INSTALL_BINDIR} /p/${CMAKE_INSTALL_DATADIR}/vibro/fonts/DejaVuSans.ttf)
file(RELATIVE_PATH VIBRO_FONT_REL_LIB /p/${CMAKE_INSTALL_LIBDIR} /p/${CMAKE_INSTALL_DATADIR}/vibro/fonts/DejaVuSans.ttf)
target_compile_definitions(vb_render PRIVATE VIBRO_FONT_FILE="${VIBRO_FONT_FILE}"
                                             VIBRO_FONT_REL_BIN="${VIBRO_FONT_REL_BIN}"
                                             VIBRO_FONT_REL_LIB="${VIBRO_FONT_REL_LIB}")
# Only libOSMesa provides GL here: linking libGL (GLX dispatch) before it makes GL calls go to a
# context-less dispatch table, so libGL is never linked. GL entry points are looked up through the
# backend's get_proc_address, which keeps an EGL backend possible.
target_link_libraries(vb_render PUBLIC vb_core
                                PRIVATE PkgConfig::OSMESA PkgConfig::PNG PkgConfig::AVFORMAT
                                        PkgConfig::AVCODEC PkgConfig::SWSCALE PkgConfig::AVUTIL
                                        PkgConfig::FREETYPE Threads::Threads m)
vibro_target_defaults(vb_render)
