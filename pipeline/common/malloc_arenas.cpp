// Two malloc arenas unless MALLOC_ARENA_MAX says otherwise (malloc_arenas.h).
#include "pipeline/common/malloc_arenas.h"

#include <malloc.h>

#include <cstdlib>

namespace facebooth {

void limit_malloc_arenas() {
  if (!std::getenv("MALLOC_ARENA_MAX")) mallopt(M_ARENA_MAX, 2);
}

}  // namespace facebooth
