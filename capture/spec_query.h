// facebooth capture (internal): the "<kind>:<where>?key=value&..." grammar
// shared by every camera and trigger spec.
//
// Contract: SpecQuery splits a spec once; `where` is everything between the
// scheme and the first '?'. Options are key=value pairs separated by '&'
// (empty items skipped, a repeated key: the last wins). Typed getters throw
// Error("<spec>: <key>: <problem>"); finish() throws for a key no getter asked
// for, listing the known ones. Numbers are read with from_chars
// (locale-independent, whole value or nothing).
#pragma once

#include <charconv>
#include <cmath>
#include <map>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "pipeline/common/error.h"

namespace facebooth::spec {

template <typename T>
T number(std::string_view text, const std::string& spec, std::string_view key) {
  T v{};
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (ec != std::errc() || end != text.data() + text.size() || text.empty()) {
    throw Error(spec, std::string(key) + ": '" + std::string(text) + "' is not a number");
  }
  return v;
}

inline std::vector<std::string_view> split(std::string_view s, char sep) {
  std::vector<std::string_view> out;
  size_t from = 0;
  while (true) {
    const size_t at = s.find(sep, from);
    out.push_back(s.substr(from, at == std::string_view::npos ? std::string_view::npos : at - from));
    if (at == std::string_view::npos) return out;
    from = at + 1;
  }
}

class SpecQuery {
 public:
  SpecQuery(const std::string& spec, std::string_view scheme) : spec_(spec) {
    if (spec.compare(0, scheme.size(), scheme) != 0) {
      throw Error(spec, "expected a spec starting with '" + std::string(scheme) + "'");
    }
    const std::string_view rest = std::string_view(spec).substr(scheme.size());
    const size_t q = rest.find('?');
    where = std::string(rest.substr(0, q));
    if (q == std::string_view::npos) return;
    for (const std::string_view item : split(rest.substr(q + 1), '&')) {
      if (item.empty()) continue;
      const size_t eq = item.find('=');
      if (eq == std::string_view::npos) throw Error(spec, "'" + std::string(item) + "' is not key=value");
      options_[std::string(item.substr(0, eq))] = std::string(item.substr(eq + 1));
    }
  }

  std::string where;

  const std::string* get(const std::string& key) {
    known_.insert(key);
    const auto it = options_.find(key);
    return it == options_.end() ? nullptr : &it->second;
  }
  template <typename T>
  void read(const std::string& key, T& out) {
    if (const std::string* v = get(key)) out = number<T>(*v, spec_, key);
  }
  void read_bool(const std::string& key, bool& out) {
    if (const std::string* v = get(key)) {
      if (*v != "0" && *v != "1") fail(key + ": '" + *v + "' is neither 0 nor 1");
      out = *v == "1";
    }
  }
  void read_list(const std::string& key, std::vector<int64_t>& out) {
    if (const std::string* v = get(key)) {
      out.clear();
      for (const auto i : split(*v, ',')) out.push_back(number<int64_t>(i, spec_, key));
    }
  }
  [[noreturn]] void fail(const std::string& problem) const { throw Error(spec_, problem); }

  // Throws for options nobody asked for.
  void finish() const {
    for (const auto& [key, value] : options_) {
      if (known_.count(key)) continue;
      std::string list;
      for (const auto& k : known_) list += (list.empty() ? "" : ", ") + k;
      fail("unknown option '" + key + "' (known: " + (list.empty() ? "none" : list) + ")");
    }
  }

 private:
  const std::string& spec_;
  std::map<std::string, std::string> options_;
  std::set<std::string> known_;
};

}  // namespace facebooth::spec
