# The face renderer: module thinkhead_native._render. It links no GL library: entry points
# are loaded at run time from the current context, and libOSMesa is dlopen()ed on demand,
# so importing it never needs a display or libGL. Only GL headers and GLM (header-only).
find_path(GLM_INCLUDE_DIR glm/glm.hpp REQUIRED)             # Debian: libglm-dev
find_path(GLCOREARB_INCLUDE_DIR GL/glcorearb.h REQUIRED)    # Debian: libgl-dev (via libosmesa6-dev)
find_path(OSMESA_INCLUDE_DIR GL/osmesa.h REQUIRED)          # Debian: libosmesa6-dev

pybind11_add_module(_render MODULE WITH_SOABI
  bindings.cpp face_renderer.cpp head_renderer.cpp soft_raster.cpp offscreen.cpp face_mesh.cpp gl_table.cpp osmesa_context.cpp)
target_include_directories(_render PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${GLM_INCLUDE_DIR}
                           ${GLCOREARB_INCLUDE_DIR} ${OSMESA_INCLUDE_DIR})
target_compile_definitions(_render PRIVATE GLM_FORCE_CXX17)
target_compile_options(_render PRIVATE -Wall -Wextra)
target_link_libraries(_render PRIVATE ${CMAKE_DL_LIBS})
if(THINKHEAD_SANITIZE)
  target_compile_options(_render PRIVATE ${_san})
  target_link_options(_render PRIVATE ${_san})
endif()
install(TARGETS _render DESTINATION thinkhead_native)
