// facebooth common: the local time as an ISO 8601 text.
//
// Contract: now_iso8601() is the wall-clock time now in the local time zone,
// "YYYY-MM-DDTHH:MM:SS+hhmm" (strftime %Y-%m-%dT%H:%M:%S%z), for the records
// people read (the daemon's job records and status history, the batch
// results file). Thread-safe (localtime_r); costs one time zone lookup.
#pragma once

#include <string>

namespace facebooth {

std::string now_iso8601();

}  // namespace facebooth
