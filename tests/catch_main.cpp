// The one Catch2 main, compiled once for every test executable.
#define CATCH_CONFIG_MAIN
#include <catch2/catch.hpp>

#if defined(__SANITIZE_ADDRESS__)
// LeakSanitizer suppressions for the ASan build (FACEBOOTH_SANITIZE=ON): GLib
// allocates a 16 KiB buffer once per process when GStreamer initialises and
// never frees it by design; it is not a leak of ours. LSan calls this hook.
extern "C" const char* __lsan_default_suppressions() { return "leak:libglib-2.0.so\n"; }
#endif
