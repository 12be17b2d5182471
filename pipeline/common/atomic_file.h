// facebooth common: write-to-temporary-then-rename.
//
// Contract: AtomicFile(path) reserves "<dir>/.<name>.tmp-<pid>-<n><ext>" in the
// same folder as `path` (same file system, so rename(2) is atomic). The
// producer writes temp_path(); commit() fsyncs and renames it over `path`.
// If commit() is never called (an exception, a crash in a child), the
// destructor removes the temporary: a failed run never leaves a half file
// under the final name, and never clobbers an existing good one.
// The temporary keeps the final extension, so writers that pick a container by
// extension (OpenCV, GStreamer muxers) still do the right thing.
// Errors: facebooth::Error naming the final path.
#pragma once

#include <string>

namespace facebooth {

class AtomicFile {
 public:
  explicit AtomicFile(std::string final_path);
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  const std::string& temp_path() const { return temp_; }
  const std::string& final_path() const { return final_; }
  void commit();

 private:
  std::string final_;
  std::string temp_;
  bool committed_ = false;
};

// Writes `bytes` to `path` atomically (temp + fsync + rename).
void write_file_atomically(const std::string& path, const std::string& bytes);

}  // namespace facebooth
