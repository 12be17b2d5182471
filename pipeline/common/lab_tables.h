// facebooth common: OpenCV's CIE Lab tables made once, outside leak checking.
//
// Takes: nothing. Guarantees: OpenCV builds its Lab conversion tables (8-bit
//   and float, both directions) on the first cvtColor to or from Lab and keeps
//   them for the life of the process, where LeakSanitizer cannot trace them: an
//   ASan build reported 4.7 MB "leaked" at the exit of every program that
//   matched a colour (the batch worker, faceboothd). prepare_lab_tables() makes
//   them on its first call (thread-safe, once), with leak checking off for
//   just that call in an ASan build, so what LSan reports stays ours. Call it
//   before a conversion to or from Lab.
// Costs: four 1-pixel conversions, once. Thread-safety: any thread.
#pragma once

namespace facebooth {

void prepare_lab_tables();

}  // namespace facebooth
