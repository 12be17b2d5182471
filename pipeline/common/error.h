// facebooth common: errors.
//
// Contract: every failure a user can cause (a bad file, a missing device, a
// wrong model) is reported as facebooth::Error carrying ONE line that names
// the input and the problem, e.g. "clip.mp4: not a video file (no video stream)".
// Programs catch Error at the top, print "facebooth: <what()>" and exit 1.
// Programming errors (broken invariants) are not Errors; they assert.
// Cost: none on the success path.
#pragma once

#include <stdexcept>
#include <string>

namespace facebooth {

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message);
  // "<subject>: <problem>", the house format.
  Error(const std::string& subject, const std::string& problem);
};

}  // namespace facebooth
