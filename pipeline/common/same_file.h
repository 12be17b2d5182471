// facebooth common: no output may replace an input.
//
// Contract:
// - same_file(a, b): true when the two paths name one file — the same path
//   once made absolute, normalised and its symlinks resolved ("./x" and "x",
//   "d/../x", a symlink and its target), or, when both exist, the same device
//   and inode (hard links, bind mounts). A path that does not exist is the
//   same file as nothing but itself (spelled another way). Empty paths are
//   never the same file as anything.
// - refuse_overwrite(output, inputs): throws Error("<output>: is the same file
//   as the input <input>; refusing to overwrite it (choose another output)")
//   for the first input that same_file() matches; empty inputs are skipped.
//   Callers run it before any work starts, for every file they will write.
// Cost: a few stat(2) calls a pair; no file is opened.
// Errors: only the refusal; unreadable paths are compared by name.
#pragma once

#include <string>
#include <vector>

namespace facebooth {

bool same_file(const std::string& a, const std::string& b);
void refuse_overwrite(const std::string& output, const std::vector<std::string>& inputs);

}  // namespace facebooth
