cmake_minimum_required(VERSION 3.18...3.31)
project(chainopt LANGUAGES C)

option(CO_BUILD_PYEXT "Build the Python extension chainopt._core" ON)
option(CO_BUILD_TESTS "Build the C unit tests (ctest)" OFF)
option(CO_WERROR "Treat C warnings as errors" OFF)
option(CO_SANITIZE "Build the core and C tests with AddressSanitizer and UBSan" OFF)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)

# --- SUNDIALS (CVODE/CVODES), from the system (Debian: libsundials-dev) ----------------------
# No version in the call: SUNDIALS' config uses SameMajorVersion, which would reject 7.x when
# asking for 6 (and ranges fail); the version is checked by hand instead.
set(CO_SUNDIALS_COMPONENTS cvodes nvecserial sunmatrixdense sunlinsoldense)
find_package(SUNDIALS REQUIRED CONFIG COMPONENTS ${CO_SUNDIALS_COMPONENTS})
if(SUNDIALS_VERSION VERSION_LESS 6.0)
  message(FATAL_ERROR "chainopt needs SUNDIALS >= 6, found ${SUNDIALS_VERSION}")
endif()
message(STATUS "SUNDIALS ${SUNDIALS_VERSION} from ${SUNDIALS_DIR}")
set(CO_SUNDIALS_TARGETS "")
foreach(c ${CO_SUNDIALS_COMPONENTS})
  list(APPEND CO_SUNDIALS_TARGETS SUNDIALS::${c})
endforeach()
if(TARGET SUNDIALS::core)  # SUNDIALS 7
  list(APPEND CO_SUNDIALS_TARGETS SUNDIALS::core)
endif()

# --- warnings (csrc only) ---------------------------------------------------------------------
set(CO_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wvla -Wimplicit-fallthrough
    -Wstrict-prototypes -Wmissing-prototypes -Wformat=2 -Wundef)
if(CO_WERROR)
  list(APPEND CO_WARNINGS -Werror)
endif()
set(CO_SAN_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=undefined
    -fno-omit-frame-pointer)

# --- the core: plain C, no Python -------------------------------------------------------------
file(GLOB CO_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/csrc/core/*.c)
add_library(chainopt_core STATIC ${CO_CORE_SOURCES})
set_target_properties(chainopt_core PROPERTIES POSITION_INDEPENDENT_CODE ON
                                               C_VISIBILITY_PRESET hidden)
target_include_directories(chainopt_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/csrc/include
                                         PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/csrc/core)
find_package(Threads REQUIRED)
target_link_libraries(chainopt_core PUBLIC ${CO_SUNDIALS_TARGETS} Threads::Threads m)
target_compile_options(chainopt_core PRIVATE ${CO_WARNINGS})
if(CO_SANITIZE)
  target_compile_options(chainopt_core PUBLIC ${CO_SAN_FLAGS})
  target_link_options(chainopt_core PUBLIC ${CO_SAN_FLAGS})
endif()

# --- the Python extension chainopt._core ------------------------------------------------------
if(CO_BUILD_PYEXT)
  find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
  file(GLOB CO_PYEXT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/csrc/pyext/*.c)
  python_add_library(_core MODULE WITH_SOABI ${CO_PYEXT_SOURCES})
  target_link_libraries(_core PRIVATE chainopt_core Python::NumPy)
  target_include_directories(_core PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/csrc/core)
  # one wheel for numpy 1.x and 2.x: build against numpy >= 2 headers, target the 1.23 C API
  target_compile_definitions(_core PRIVATE NPY_TARGET_VERSION=NPY_1_23_API_VERSION
                                           NPY_NO_DEPRECATED_API=NPY_1_7_API_VERSION)
  # Python's module-slot API stores function pointers as void* (PyModuleDef_Slot), which ISO C
  # -Wpedantic rejects; everything else is checked as in the core.
  set(CO_PYEXT_WARNINGS ${CO_WARNINGS})
  list(REMOVE_ITEM CO_PYEXT_WARNINGS -Wpedantic)
  target_compile_options(_core PRIVATE ${CO_PYEXT_WARNINGS})
  set_target_properties(_core PROPERTIES C_VISIBILITY_PRESET hidden)
  install(TARGETS _core LIBRARY DESTINATION chainopt)
endif()

# --- C unit tests -----------------------------------------------------------------------------
if(CO_BUILD_TESTS)
  enable_testing()
  file(GLOB CO_C_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tests/c/test_*.c)
  foreach(src ${CO_C_TESTS})
    get_filename_component(name ${src} NAME_WE)
    add_executable(${name} ${src})
    target_link_libraries(${name} PRIVATE chainopt_core)
    target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/csrc/core
                                               ${CMAKE_CURRENT_SOURCE_DIR}/tests/c)
    target_compile_options(${name} PRIVATE ${CO_WARNINGS})
    add_test(NAME ${name} COMMAND ${name})
    if(CO_SANITIZE)
      set_tests_properties(${name} PROPERTIES ENVIRONMENT
        "ASAN_OPTIONS=detect_leaks=1:abort_on_error=1;UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1")
    endif()
  endforeach()
endif()
