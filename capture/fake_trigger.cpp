#include "capture/fake_trigger.h"

#include <charconv>
#include <cmath>
#include <fstream>
#include <sstream>

#include "pipeline/common/error.h"

namespace facebooth {

namespace {

std::string format_seconds(double s) {
  std::ostringstream o;
  o << s;
  return o.str();
}

}  // namespace

TriggerScript parse_trigger_script(const std::string& text, const std::string& name) {
  TriggerScript script;
  script.name = name;
  std::istringstream in(text);
  std::string raw;
  for (int line = 1; std::getline(in, raw); ++line) {
    const auto fail = [&](const std::string& problem) {
      throw Error(name + ":" + std::to_string(line), problem);
    };
    std::string content = raw.substr(0, raw.find('#'));
    if (!content.empty() && content.back() == '\r') content.pop_back();  // CRLF files
    std::istringstream fields(content);
    std::string when, what, extra;
    if (!(fields >> when)) continue;  // blank or comment only
    fields >> what;
    fields >> extra;
    if (what.empty() || !extra.empty()) {
      fail("expected '<seconds> press|release', got '" + content + "'");
    }
    TriggerScript::Step step;
    step.line = line;
    // from_chars: locale-independent, and rejects "1.5s" instead of reading 1.5.
    const auto [end, ec] = std::from_chars(when.data(), when.data() + when.size(), step.at_s);
    if (ec != std::errc() || end != when.data() + when.size() || !std::isfinite(step.at_s) || step.at_s < 0) {
      fail("time '" + when + "' is not a number of seconds >= 0");
    }
    if (what == "press") {
      step.kind = TriggerEvent::Kind::Press;
    } else if (what == "release") {
      step.kind = TriggerEvent::Kind::Release;
    } else {
      fail("event '" + what + "' is neither 'press' nor 'release'");
    }
    if (!script.steps.empty() && step.at_s < script.steps.back().at_s) {
      fail("time " + format_seconds(step.at_s) + " is before the previous event's " +
           format_seconds(script.steps.back().at_s) + " (line " + std::to_string(script.steps.back().line) + ")");
    }
    script.steps.push_back(step);
  }
  return script;
}

TriggerScript load_trigger_script(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path, "cannot open trigger script");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw Error(path, "cannot read trigger script");
  return parse_trigger_script(text.str(), path);
}

FakeTrigger::FakeTrigger(TriggerScript script, std::optional<int64_t> origin_us)
    : script_(std::move(script)), origin_us_(origin_us ? *origin_us : steady_now_us()) {}

FakeTrigger::~FakeTrigger() { stop(); }

void FakeTrigger::stop() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopped_ = true;
  }
  cv_.notify_all();
}

bool FakeTrigger::finished() const {
  std::lock_guard<std::mutex> lock(mu_);
  return next_ >= script_.steps.size();
}

std::optional<TriggerEvent> FakeTrigger::wait(std::chrono::microseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  std::unique_lock<std::mutex> lock(mu_);
  while (!stopped_) {
    auto until = deadline;
    if (next_ < script_.steps.size()) {
      const TriggerScript::Step& step = script_.steps[next_];
      const int64_t at_us = origin_us_ + std::llround(step.at_s * 1e6);
      const auto due = from_steady_us(at_us);
      if (std::chrono::steady_clock::now() >= due) {
        ++next_;
        return TriggerEvent{step.kind, at_us};
      }
      until = std::min(until, due);
    }
    if (std::chrono::steady_clock::now() >= deadline) return std::nullopt;
    // Wakes early only for stop(); spurious wake-ups just loop.
    cv_.wait_until(lock, until, [this] { return stopped_; });
  }
  return std::nullopt;
}

}  // namespace facebooth
