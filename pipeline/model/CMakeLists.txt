find_package(OpenMesh REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(XXHASH REQUIRED IMPORTED_TARGET libxxhash)
add_library(fb_model STATIC
  tensor.cpp pose.cpp model_file.cpp annotations.cpp render.cpp
  ict_source.cpp default_source.cpp scan_columns.cpp mediapipe_mesh.cpp decimate.cpp)
target_include_directories(fb_model PUBLIC ${PROJECT_SOURCE_DIR})
target_include_directories(fb_model SYSTEM PRIVATE /usr/include)
target_link_libraries(fb_model PUBLIC fb_common Eigen3::Eigen opencv_core opencv_imgproc
  PRIVATE OpenMeshCore OpenMeshTools PkgConfig::XXHASH nlohmann_json::nlohmann_json)
