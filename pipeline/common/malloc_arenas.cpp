// Two malloc arenas, frame-sized buffers kept in them, unless the
// environment says otherwise (malloc_arenas.h).
#include "pipeline/common/malloc_arenas.h"

#include <malloc.h>

#include <cstdlib>

namespace facebooth {

void limit_malloc_arenas() {
  if (!std::getenv("MALLOC_ARENA_MAX")) mallopt(M_ARENA_MAX, 2);
  if (!std::getenv("MALLOC_MMAP_THRESHOLD_")) mallopt(M_MMAP_THRESHOLD, 32 << 20);
  if (!std::getenv("MALLOC_TRIM_THRESHOLD_")) mallopt(M_TRIM_THRESHOLD, 512 << 20);
}

}  // namespace facebooth
