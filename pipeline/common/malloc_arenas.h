// facebooth common: the process's glibc malloc arenas, two at most.
//
// Contract: limit_malloc_arenas() sets M_ARENA_MAX to 2 unless the
//   environment's MALLOC_ARENA_MAX says otherwise (that one wins). Call it
//   first in main(), before any thread is made: an arena is given to a
//   thread when it first allocates, and the cap holds only for arenas made
//   after it (bench_soak, called after its fixture's threads: 9 arenas,
//   peak RSS +7 % over 40 takes; called first: 2 arenas, flat).
// Why: glibc gives threads arenas of their own, up to 8 a core, and each
//   keeps what its threads freed. A replay makes many (decoders, encoder,
//   prefetchers, align and blend workers, GStreamer's), and frame-sized
//   buffers freed on one and wanted on another were held twice.
//   Measured (bench_replay, 1280×720 10 s, 2 cores, alternating runs): peak
//   RSS 570–586 MB with the default arenas, 480–487 MB with two; wall time
//   the same (9.32–9.59 against 9.42–9.46 s). The daemon's soak figures are
//   in daemon.cpp.
// Cost: one mallopt call.
#pragma once

namespace facebooth {

void limit_malloc_arenas();

}  // namespace facebooth
