// The default face model for the align and retime tests, loaded once per process.
#pragma once

#include "pipeline/model/model.h"

namespace facebooth::test {
// FaceModel::default_path() (the build's share/facebooth/default.fbm, set by
// fb_add_test through FACEBOOTH_DATA_DIR); if it was not built yet, the same
// model built from the MediaPipe package that scripts/setup fetched.
const FaceModel& face_model();
}  // namespace facebooth::test
