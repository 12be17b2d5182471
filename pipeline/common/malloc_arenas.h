// facebooth common: the process's glibc malloc arenas, two at most, and
// frame-sized buffers kept in them.
//
// Contract: limit_malloc_arenas() sets M_ARENA_MAX to 2, M_MMAP_THRESHOLD to
//   32 MiB and M_TRIM_THRESHOLD to 512 MiB, each unless the environment's
//   MALLOC_ARENA_MAX, MALLOC_MMAP_THRESHOLD_ or MALLOC_TRIM_THRESHOLD_ says
//   otherwise (that one wins). Call it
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
//   The thresholds: a frame's buffers (a 1080p BGR frame is 6 MB, and a
//   composited frame makes several frame-sized masks) come from the arenas
//   and stay there when freed, instead of mmap'd and unmapped each frame
//   (glibc's dynamic threshold would follow, but the arenas' tops were
//   trimmed back after each frame, and every page faulted in again).
//   Measured (`facebooth replay` of 10 s 1080p into a prepared target, 2
//   cores, one run each): 31.2 → 26.9 s wall, 6.2 → 2.0 s system time,
//   1.0 M → 0.27 M page faults; peak RSS the same (947 / 960 MB).
// Cost: three mallopt calls.
#pragma once

namespace facebooth {

void limit_malloc_arenas();

}  // namespace facebooth
