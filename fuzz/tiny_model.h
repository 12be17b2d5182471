// facebooth fuzzing: a tiny face model (72 vertices, 2 x 2 x 1 scans), built
// in memory, for the targets that parse files checked against a model and for
// the seed corpus of the model-file target (fuzz/make_seeds).
#pragma once

#include "pipeline/model/model.h"

namespace facebooth::fuzz {

ScanSet tiny_scan_set();
const FaceModel& tiny_model();

}  // namespace facebooth::fuzz
