// libFuzzer target: the status server's request handling (http_response,
// firmware-app/daemon/status_server.cpp): whatever a client sends, one
// well-formed HTTP/1.1 response (cpp-httplib writes 1.1) — and nothing for
// nothing (status_server.h: a client that sends no byte gets no answer; the
// first input libFuzzer runs is the empty one).
#include "firmware-app/daemon/status_server.h"
#include "fuzz/fuzz_util.h"

using namespace facebooth;
using fuzz::require;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string request(reinterpret_cast<const char*>(data), size);
  try {
    const std::string r = daemon::http_response(request, [] { return std::string(R"({"state":"idle"})"); });
    if (request.empty()) {
      require(r.empty(), "no response to an empty request");
      return 0;
    }
    require(r.rfind("HTTP/1.1 ", 0) == 0, "response starts with the status line");
    require(r.find("\r\n\r\n") != std::string::npos, "response has a header end");
  } catch (const std::exception& e) {
    fuzz::finding(std::string("exception escaped the request handler: ") + e.what());
  }
  return 0;
}
