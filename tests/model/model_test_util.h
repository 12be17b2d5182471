#pragma once
#include <string>

#include "pipeline/model/model.h"

namespace facebooth::test {
// Built once per test process (the builds take about a second each).
const ScanSet& default_scans();
const FaceModel& default_model();
const ScanSet& ict_scans();
const FaceModel& ict_model();
std::string temp_path(const std::string& name);

// Checks every property of a built model the rest of the pipeline relies on.
void check_reproduces_scans(const ScanSet& s, const FaceModel& m, double tolerance);
void check_annotations(const ScanSet& s, double mirror_tolerance);
void check_marker_fit(const FaceModel& m);
}  // namespace facebooth::test
