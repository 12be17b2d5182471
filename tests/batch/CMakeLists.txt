fb_add_test(test_batch SOURCES test_batch.cpp LIBS fb_batch fb_fixtures fb_media)
# The end-to-end case runs the real binary.
add_dependencies(test_batch facebooth)

# Against real Slurm (Debian's slurm-wlm and munge): a single-node cluster on
# localhost in a temporary folder, a 3-shot manifest submitted with --slurm
# --submit. Exit 77 (skipped, with the reason) when the daemons cannot start.
add_test(NAME "batch_slurm: a 3-shot manifest as a Slurm array job on a one-node cluster"
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/slurm_test.sh ${CMAKE_RUNTIME_OUTPUT_DIRECTORY} ${FACEBOOTH_CACHE_DIR})
set_tests_properties("batch_slurm: a 3-shot manifest as a Slurm array job on a one-node cluster" PROPERTIES
  SKIP_RETURN_CODE 77 TIMEOUT 600
  ENVIRONMENT "FACEBOOTH_DATA_DIR=${FACEBOOTH_BUILD_SHARE}")
