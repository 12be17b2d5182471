// facebooth common: where data files live.
//
// Contract: data_dirs() lists, in search order, the folders that may hold
// facebooth's installed data (default face model, fetched photos):
//   1. $FACEBOOTH_DATA_DIR, if set;
//   2. <folder of the running executable>/../share/facebooth (build tree and
//      install tree have the same layout);
//   3. <install prefix>/share/facebooth.
// find_data_file(name) returns the first existing "<dir>/<name>" or throws
// Error naming every folder it looked in. cache_dir() is where scripts/setup
// put what it fetched from the package registries ($FACEBOOTH_CACHE_DIR or the
// source tree's .cache/).
#pragma once

#include <string>
#include <vector>

namespace facebooth {

std::vector<std::string> data_dirs();
std::string find_data_file(const std::string& name);
std::string cache_dir();
std::string executable_dir();

}  // namespace facebooth
