# Included into each CMake package of this workspace by `make setup` (CMAKE_PROJECT_INCLUDE),
# which builds against the ROS 2 Jazzy wheels from PyPI. Not needed with ROS 2 from apt, where
# the packages build with a plain `colcon build`.
#
# The wheels' exported CMake targets (<venv>/share/*/cmake/*rosidl_generator_py*Export.cmake)
# name the include directories of the machine the wheels were built on (its Python headers and
# numpy's), and CMake refuses a target whose include directory does not exist. At the end of
# the package's CMakeLists (so after every find_package), each such directory of an imported
# target is replaced with this interpreter's: the installed files stay as they are.

find_package(Python3 REQUIRED COMPONENTS Interpreter)
execute_process(
  COMMAND "${Python3_EXECUTABLE}" -c
    "import sysconfig, numpy; print(sysconfig.get_paths()['include']); print(numpy.get_include())"
  OUTPUT_VARIABLE _pypi_wheels_includes OUTPUT_STRIP_TRAILING_WHITESPACE
  RESULT_VARIABLE _pypi_wheels_result)
if(NOT _pypi_wheels_result EQUAL 0)
  message(FATAL_ERROR "pypi_wheels.cmake: ${Python3_EXECUTABLE} cannot import numpy")
endif()
string(REPLACE "\n" ";" _pypi_wheels_includes "${_pypi_wheels_includes}")
list(GET _pypi_wheels_includes 0 PYPI_WHEELS_PYTHON_INCLUDE)
list(GET _pypi_wheels_includes 1 PYPI_WHEELS_NUMPY_INCLUDE)

function(pypi_wheels_fix_include_dirs)
  get_property(targets DIRECTORY PROPERTY IMPORTED_TARGETS)
  set(count 0)
  foreach(target IN LISTS targets)
    get_target_property(dirs ${target} INTERFACE_INCLUDE_DIRECTORIES)
    if(NOT dirs)
      continue()
    endif()
    set(fixed "")
    set(changed FALSE)
    foreach(dir IN LISTS dirs)
      if(NOT dir MATCHES "\\$<" AND NOT EXISTS "${dir}")
        if(dir MATCHES "/include/python3\\.[0-9]+$")
          set(dir "${PYPI_WHEELS_PYTHON_INCLUDE}")
          set(changed TRUE)
        elseif(dir MATCHES "/numpy/(_core|core)/include$")
          set(dir "${PYPI_WHEELS_NUMPY_INCLUDE}")
          set(changed TRUE)
        endif()
      endif()
      list(APPEND fixed "${dir}")
    endforeach()
    if(changed)
      set_target_properties(${target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${fixed}")
      math(EXPR count "${count} + 1")
    endif()
  endforeach()
  if(count)
    message(STATUS "pypi_wheels.cmake: include directories of ${count} imported targets "
                   "pointed at ${PYPI_WHEELS_PYTHON_INCLUDE} and ${PYPI_WHEELS_NUMPY_INCLUDE}")
  endif()
endfunction()

cmake_language(DEFER CALL pypi_wheels_fix_include_dirs)
