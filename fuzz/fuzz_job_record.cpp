// libFuzzer target: faceboothd's job records (load_job, firmware-app/daemon/job.cpp),
// read back from <state>/jobs/ at every start (crash recovery).
#include "firmware-app/daemon/job.h"
#include "fuzz/fuzz_util.h"

using namespace facebooth;
using fuzz::require;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = fuzz::write_scratch("take.json", std::string_view(reinterpret_cast<const char*>(data), size));
  fuzz::expect_names(path, [&] { (void)daemon::load_job(path); });
  return 0;
}
