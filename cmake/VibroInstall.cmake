# cmake --install <build> --prefix P: bin/vibro, lib/libvibro.so with its headers and
# pkg-config file, the font the renderer draws text with (the shaders are embedded in the
# binary and the library), the man page, bash completion and the Python module. Every path
# the installed files use to find each other is relative, so the prefix may be moved.
install(TARGETS vibro RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(TARGETS vibro_shared LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
foreach(d src/engine/include/vibro src/io/include/vibro src/api/include/vibro)
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/${d}/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/vibro
          FILES_MATCHING PATTERN "*.h")
endforeach()
if(TARGET vb_render)
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/src/render/include/vibro/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/vibro
          FILES_MATCHING PATTERN "*.h")
  install(FILES ${VIBRO_FONT_FILE} DESTINATION ${CMAKE_INSTALL_DATADIR}/vibro/fonts RENAME DejaVuSans.ttf)
  if(EXISTS /usr/share/doc/fonts-dejavu-core/copyright)
    install(FILES /usr/share/doc/fonts-dejavu-core/copyright DESTINATION ${CMAKE_INSTALL_DATADIR}/vibro/fonts
            RENAME DejaVuSans.copyright)
  endif()
endif()

# pkg-config: prefix relative to the .pc file (${pcfiledir}); the headers include hdf5.h
# (vibro/h5out.h), whence Requires.private hdf5 for its include directory.
file(RELATIVE_PATH VIBRO_PC_TO_PREFIX /p/${CMAKE_INSTALL_LIBDIR}/pkgconfig /p)
string(REGEX REPLACE "/$" "" VIBRO_PC_TO_PREFIX "${VIBRO_PC_TO_PREFIX}")
configure_file(${PROJECT_SOURCE_DIR}/cmake/vibro.pc.in ${PROJECT_BINARY_DIR}/vibro.pc @ONLY)
install(FILES ${PROJECT_BINARY_DIR}/vibro.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)

# Man page from the help texts themselves (vibro --help, every <command> --help, the help
# topics), by help2man.
find_program(HELP2MAN help2man)
if(NOT HELP2MAN)
  message(FATAL_ERROR "help2man not found: install the Debian package 'help2man' (apt-get install help2man)")
endif()
add_custom_command(OUTPUT ${PROJECT_BINARY_DIR}/vibro.1
  COMMAND ${CMAKE_COMMAND} -E env ASAN_OPTIONS=detect_leaks=0
          ${PROJECT_SOURCE_DIR}/cmake/man_page.sh ${HELP2MAN} $<TARGET_FILE:vibro> ${PROJECT_BINARY_DIR}/vibro.1
  DEPENDS vibro ${PROJECT_SOURCE_DIR}/cmake/man_page.sh
  COMMENT "Generating the man page vibro.1 from the help texts" VERBATIM)
add_custom_target(vibro_man ALL DEPENDS ${PROJECT_BINARY_DIR}/vibro.1)
install(FILES ${PROJECT_BINARY_DIR}/vibro.1 DESTINATION ${CMAKE_INSTALL_MANDIR}/man1)

install(FILES ${PROJECT_SOURCE_DIR}/tools/vibro-completion.bash DESTINATION ${CMAKE_INSTALL_DATADIR}/bash-completion/completions
        RENAME vibro)

# Python module: under the prefix's site directory (Debian: lib/python3/dist-packages for
# /usr, lib/python3.X/dist-packages for other prefixes, which /usr/local's python3 searches);
# _config.py gives the module the library's path relative to its own directory.
# Debian's interpreter (where python3-numpy is), not whatever python3 comes first on PATH.
find_program(VIBRO_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
find_program(VIBRO_PYTHON NAMES python3)
if(NOT VIBRO_PYTHON)
  message(FATAL_ERROR "python3 not found: install the Debian package 'python3' (apt-get install python3)")
endif()
execute_process(COMMAND ${VIBRO_PYTHON} -c "import sys; print('%d.%d' % sys.version_info[:2])"
                OUTPUT_VARIABLE py_version OUTPUT_STRIP_TRAILING_WHITESPACE)
if(CMAKE_INSTALL_PREFIX STREQUAL "/usr")
  set(py_default lib/python3/dist-packages)
else()
  set(py_default lib/python${py_version}/dist-packages)
endif()
set(VIBRO_PYTHON_DIR ${py_default} CACHE STRING "Install directory of the Python module, relative to the prefix")
file(RELATIVE_PATH VIBRO_PY_TO_LIB /p/${VIBRO_PYTHON_DIR}/vibro /p/${CMAKE_INSTALL_LIBDIR})
file(WRITE ${PROJECT_BINARY_DIR}/python/_config.py
     "# written by cmake --install: where libvibro lies relative to this package\n"
     "LIBRARY = \"${VIBRO_PY_TO_LIB}/libvibro.so.${PROJECT_VERSION_MAJOR}\"\n")
install(FILES ${PROJECT_SOURCE_DIR}/python/vibro/__init__.py ${PROJECT_BINARY_DIR}/python/_config.py
        DESTINATION ${VIBRO_PYTHON_DIR}/vibro)
