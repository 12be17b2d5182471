// replay's passes run on two threads: this one and a helper, each taking
// frames as they come. One helper for all of them, so that every pass joins
// its helper on every path (an Error included) and rethrows what it threw.
#pragma once

#include <exception>
#include <thread>

namespace facebooth {

// Runs `helper` on a second thread while `main` runs on this one. If `main`
// throws, `stop()` is called (so the helper can end early), the helper is
// joined, and main's exception goes on; else, once both are done, the
// helper's exception (if any) is rethrown here.
template <class Helper, class Main, class Stop>
void on_two_threads(Helper&& helper, Main&& main, Stop&& stop) {
  std::exception_ptr helper_error;
  std::thread thread([&] {
    try {
      helper();
    } catch (...) {
      helper_error = std::current_exception();
    }
  });
  try {
    main();
  } catch (...) {
    stop();
    thread.join();
    throw;
  }
  thread.join();
  if (helper_error) std::rethrow_exception(helper_error);
}

}  // namespace facebooth
