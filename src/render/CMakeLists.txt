# Renderer: add_library(vb_render STATIC ...) (owned by src/render)
