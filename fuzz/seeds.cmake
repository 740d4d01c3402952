# Makes the fuzz targets' seed folders from the files they copy, at build time (the mg_fuzz_seeds
# target of fuzz/CMakeLists.txt runs it on every build), so each seed exists once in the sources:
#   OUT/case/   every invalid input tests/reliability/corpus/NAME as invalid_NAME, and every
#               shipped case and sweep cases/PATH.pbtxt as PATH with '/' as '_' (default.pbtxt,
#               paper_asymmetry.pbtxt, microgrid_cigre_lv_islanded.pbtxt, ...)
#   OUT/sweep/  every shipped sweep (cases/**/*_sweep.pbtxt, named as above) and the hand-written
#               sweep seeds fuzz/sweep_seeds/*.pbtxt
# Both folders are made afresh, so a file removed from the sources leaves them too.
#   cmake -DSOURCE_DIR=<repository> -DOUT=<folder> -P fuzz/seeds.cmake
cmake_minimum_required(VERSION 3.22)
foreach(var SOURCE_DIR OUT)
  if(NOT DEFINED ${var})
    message(FATAL_ERROR "fuzz/seeds.cmake: -D${var}=... is missing")
  endif()
endforeach()

file(REMOVE_RECURSE ${OUT}/case ${OUT}/sweep)
file(MAKE_DIRECTORY ${OUT}/case ${OUT}/sweep)

file(GLOB invalid RELATIVE ${SOURCE_DIR}/tests/reliability/corpus
     ${SOURCE_DIR}/tests/reliability/corpus/*)
foreach(name IN LISTS invalid)
  file(COPY_FILE ${SOURCE_DIR}/tests/reliability/corpus/${name} ${OUT}/case/invalid_${name})
endforeach()

file(GLOB_RECURSE shipped RELATIVE ${SOURCE_DIR}/cases ${SOURCE_DIR}/cases/*.pbtxt)
foreach(path IN LISTS shipped)
  string(REPLACE "/" "_" name ${path})
  file(COPY_FILE ${SOURCE_DIR}/cases/${path} ${OUT}/case/${name})
  if(name MATCHES "_sweep\\.pbtxt$")
    file(COPY_FILE ${SOURCE_DIR}/cases/${path} ${OUT}/sweep/${name})
  endif()
endforeach()

file(GLOB hand_written RELATIVE ${SOURCE_DIR}/fuzz/sweep_seeds
     ${SOURCE_DIR}/fuzz/sweep_seeds/*.pbtxt)
foreach(name IN LISTS hand_written)
  file(COPY_FILE ${SOURCE_DIR}/fuzz/sweep_seeds/${name} ${OUT}/sweep/${name})
endforeach()
