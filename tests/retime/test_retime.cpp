// Retiming (§5, Eq. 6): DTW against a brute-force twin, and known time warps
// between lip-loop sequences generated from the default face model.
#include <catch2/catch.hpp>
#include <cmath>
#include <functional>
#include <random>

#include "../align/test_face.h"
#include "pipeline/common/error.h"
#include "pipeline/retime/retime.h"

using namespace facebooth;

namespace {

// Every monotonic path from (0, 0) to (n−1, m−1) with steps (1,0), (0,1), (1,1).
double brute_force_dtw(const Eigen::MatrixXd& c) {
  std::function<double(Eigen::Index, Eigen::Index)> walk = [&](Eigen::Index i, Eigen::Index j) -> double {
    if (i == c.rows() - 1 && j == c.cols() - 1) return c(i, j);
    double best = std::numeric_limits<double>::infinity();
    if (i + 1 < c.rows()) best = std::min(best, walk(i + 1, j));
    if (j + 1 < c.cols()) best = std::min(best, walk(i, j + 1));
    if (i + 1 < c.rows() && j + 1 < c.cols()) best = std::min(best, walk(i + 1, j + 1));
    return c(i, j) + best;
  };
  return walk(0, 0);
}

// The mouth-opening signal in [0, 1] and a second, slower viseme mix.
double mouth_open(double t) { return 0.5 + 0.27 * std::sin(2 * M_PI * 1.1 * t + 0.3) + 0.23 * std::sin(2 * M_PI * 0.63 * t + 1.9); }
double rounding(double t) { return 0.3 * (0.5 + 0.5 * std::sin(2 * M_PI * 0.41 * t + 0.7)); }

// The inner-lip loop of `identity` speaking the signals at times τ(k / fps).
std::vector<Eigen::Matrix3Xf> lips(const std::string& identity, int frames, double fps,
                                   const std::function<double(double)>& tau) {
  const FaceModel& m = test::face_model();
  const Weights rest = m.named_weights(identity, "neutral", "rest");
  const Eigen::VectorXf aa = m.named_weights(identity, "neutral", "aa").vis;
  const Eigen::VectorXf oo = m.named_weights(identity, "neutral", "oo").vis;
  std::vector<Eigen::Matrix3Xf> out;
  for (int k = 0; k < frames; ++k) {
    const double t = tau(k / fps);
    Weights w = rest;
    // Affine in the viseme weights, so the face is the same mix of the scans (Eq. 1 is linear in w_vis).
    w.vis = rest.vis + static_cast<float>(mouth_open(t)) * (aa - rest.vis) + static_cast<float>(rounding(t)) * (oo - rest.vis);
    out.push_back(lip_loop(m.topology().inner_lip_loop, m.face(w)));
  }
  return out;
}

// fixtures' generate_pair warp: strictly increasing for a < T / 2π, fixed ends.
struct Warp {
  double a, T;
  double operator()(double t) const { return t + a * std::sin(2 * M_PI * t / T); }
  double inverse(double s) const {
    double lo = 0, hi = T;
    for (int i = 0; i < 60; ++i) ((*this)((lo + hi) / 2) < s ? lo : hi) = (lo + hi) / 2;
    return (lo + hi) / 2;
  }
};

void check_smooth_map(const RetimeMap& r, int other_frames) {
  REQUIRE(r.map.size() == r.smooth.size());
  int worst_step = 0;
  for (size_t k = 1; k < r.map.size(); ++k) {
    CHECK(r.smooth[k] >= r.smooth[k - 1] - 1e-9);
    CHECK(r.map[k] >= r.map[k - 1]);
    worst_step = std::max(worst_step, r.map[k] - r.map[k - 1]);
  }
  INFO("largest step " << worst_step);
  CHECK(worst_step <= 2);
  for (int v : r.map) CHECK((v >= 0 && v < other_frames));
}

// Fraction of frames within ±1 frame of the truth; prints the numbers.
double recovered(const RetimeMap& r, const std::function<double(int)>& truth, const char* what) {
  int ok = 0;
  double worst = 0;
  for (size_t k = 0; k < r.map.size(); ++k) {
    const double e = std::abs(r.map[k] - truth(static_cast<int>(k)));
    worst = std::max(worst, e);
    ok += e <= 1.0;
  }
  const double f = static_cast<double>(ok) / static_cast<double>(r.map.size());
  WARN(what << ": " << 100 * f << " % of " << r.map.size() << " frames within 1 frame of the true warp, worst "
            << worst << " frames, DTW cost " << r.cost);
  return f;
}

}  // namespace

TEST_CASE("DTW equals a brute-force search over every monotonic path on random small cost matrices") {
  std::mt19937 rng(6);
  std::uniform_int_distribution<int> size(1, 6);
  std::uniform_real_distribution<double> u(0, 1);
  for (int trial = 0; trial < 300; ++trial) {
    Eigen::MatrixXd c(size(rng), size(rng));
    for (Eigen::Index i = 0; i < c.size(); ++i) c(i) = trial % 3 == 0 ? std::floor(3 * u(rng)) : u(rng);  // ties too
    const DtwPath d = dtw(c);
    REQUIRE(d.cost == Approx(brute_force_dtw(c)).margin(1e-12));
    REQUIRE(d.path.front() == std::make_pair(0, 0));
    REQUIRE(d.path.back() == std::make_pair(static_cast<int>(c.rows() - 1), static_cast<int>(c.cols() - 1)));
    double along = 0;
    for (size_t k = 0; k < d.path.size(); ++k) {
      along += c(d.path[k].first, d.path[k].second);
      if (k == 0) continue;
      const int di = d.path[k].first - d.path[k - 1].first, dj = d.path[k].second - d.path[k - 1].second;
      REQUIRE(((di == 0 || di == 1) && (dj == 0 || dj == 1) && di + dj > 0));
    }
    REQUIRE(along == Approx(d.cost).margin(1e-12));
  }
  CHECK_THROWS_AS(dtw(Eigen::MatrixXd(0, 3)), Error);
}

TEST_CASE("Eq. 6: symmetric in source and target, zero on the diagonal, blind to a constant offset") {
  const auto a = lips("canonical", 40, 30, [](double t) { return t; });
  auto shifted = a;
  for (auto& f : shifted) f.colwise() += Eigen::Vector3f(0.5f, -1, 2);  // position differs, motion does not
  const Eigen::MatrixXd c = retime_cost_matrix(a, shifted);
  REQUIRE(c.rows() == 40);
  CHECK(c.diagonal().cwiseAbs().maxCoeff() < 1e-4);
  CHECK((c - retime_cost_matrix(shifted, a).transpose()).cwiseAbs().maxCoeff() < 1e-6);
  CHECK(c.maxCoeff() > 100 * std::max(1e-6, c.diagonal().cwiseAbs().maxCoeff()));
  // One-vertex loops: the cost is twice the velocity difference.
  std::vector<Eigen::Matrix3Xf> p(3, Eigen::Matrix3Xf::Zero(3, 1)), q(3, Eigen::Matrix3Xf::Zero(3, 1));
  p[1](0, 0) = 1, p[2](0, 0) = 2;  // velocity 1 everywhere
  q[2](1, 0) = 2;                  // velocities (0,0,0), (0,1,0), (0,2,0)
  const Eigen::MatrixXd c1 = retime_cost_matrix(p, q);
  CHECK(c1(0, 0) == Approx(2 * 1.0));
  CHECK(c1(1, 1) == Approx(2 * std::sqrt(2.0)));
  CHECK(c1(2, 2) == Approx(2 * std::sqrt(5.0)));
}

TEST_CASE("identical sequences give the identity map") {
  const auto a = lips("canonical", 150, 30, [](double t) { return t; });
  for (RetimeDirection d : {RetimeDirection::SourceToTarget, RetimeDirection::TargetToSource}) {
    RetimeOptions o;
    o.direction = d;
    const RetimeMap r = retime(a, a, o);
    REQUIRE(r.map.size() == a.size());
    for (size_t k = 0; k < a.size(); ++k) CHECK(r.map[k] == static_cast<int>(k));
    CHECK(r.cost < 1e-3);
    CHECK(r.path.size() == a.size());
  }
}

TEST_CASE("a known time warp between two faces is recovered within one frame on 95 % of the frames") {
  const int frames = 300;
  const double fps = 30;
  const Warp warp{0.3, (frames - 1) / fps};
  // Target frame k shows the source's mouth state at warp(k / fps); the target is another identity.
  const auto source = lips("canonical", frames, fps, [](double t) { return t; });
  const auto target = lips("id5", frames, fps, warp);
  SECTION("source to target: one source frame per target frame") {
    const RetimeMap r = retime(source, target, {});
    REQUIRE(r.map.size() == static_cast<size_t>(frames));
    CHECK(recovered(r, [&](int k) { return fps * warp(k / fps); }, "source->target, 30 fps") >= 0.95);
    check_smooth_map(r, frames);
  }
  SECTION("target to source: one target frame per source frame") {
    RetimeOptions o;
    o.direction = RetimeDirection::TargetToSource;
    const RetimeMap r = retime(source, target, o);
    REQUIRE(r.map.size() == static_cast<size_t>(frames));
    CHECK(recovered(r, [&](int s) { return fps * warp.inverse(s / fps); }, "target->source, 30 fps") >= 0.95);
    check_smooth_map(r, frames);
  }
  SECTION("the low-pass removes DTW's stair-steps") {
    const RetimeMap r = retime(source, target, {});
    int raw_repeats = 0, raw_jumps = 0;  // target frames on one source frame / source frames skipped
    for (size_t k = 1; k < r.path.size(); ++k) {
      raw_repeats += r.path[k].first == r.path[k - 1].first;
      raw_jumps += r.path[k].second == r.path[k - 1].second;
    }
    int repeats = 0;
    for (size_t k = 1; k < r.map.size(); ++k) repeats += r.map[k] == r.map[k - 1];
    WARN("raw path: " << raw_repeats << " held and " << raw_jumps << " skipped frames; smoothed: " << repeats << " held");
    CHECK(repeats <= raw_repeats);
  }
}

TEST_CASE("different frame rates (source 25 fps, target 30 fps) are resampled by time") {
  const double T = 9.6;  // seconds
  const Warp warp{0.25, T};
  const auto source = lips("canonical", static_cast<int>(T * 25) + 1, 25, [](double t) { return t; });
  const auto target = lips("id3", static_cast<int>(T * 30) + 1, 30, warp);
  RetimeOptions o;
  o.source_fps = 25;
  o.target_fps = 30;
  const RetimeMap r = retime(source, target, o);
  REQUIRE(r.map.size() == target.size());
  CHECK(recovered(r, [&](int k) { return 25 * warp(k / 30.0); }, "source->target, 25 -> 30 fps") >= 0.95);
  check_smooth_map(r, static_cast<int>(source.size()));
  for (size_t k = 1; k < r.path.size(); ++k) {  // the path is in original frames and still a DTW path
    CHECK(r.path[k].first - r.path[k - 1].first <= 1);
    CHECK(r.path[k].second - r.path[k - 1].second <= 1);
  }
  o.direction = RetimeDirection::TargetToSource;
  const RetimeMap back = retime(source, target, o);
  REQUIRE(back.map.size() == source.size());
  CHECK(recovered(back, [&](int s) { return 30 * warp.inverse(s / 25.0); }, "target->source, 25 -> 30 fps") >= 0.95);
  check_smooth_map(back, static_cast<int>(target.size()));
}

TEST_CASE("a variable-frame-rate target is retimed on its frames' real times") {
  // The target speaks warp(t) at 30 fps with every 4th frame dropped (its
  // times kept): 0.75 of the frames, irregular intervals, average 22.5 fps.
  const double T = 9.6;
  const Warp warp{0.25, T};
  const auto source = lips("canonical", static_cast<int>(T * 30) + 1, 30, [](double t) { return t; });
  const auto full = lips("id3", static_cast<int>(T * 30) + 1, 30, warp);
  std::vector<Eigen::Matrix3Xf> target;
  std::vector<double> times;
  for (size_t k = 0; k < full.size(); ++k)
    if (k % 4 != 0) target.push_back(full[k]), times.push_back(static_cast<double>(k) / 30);
  RetimeOptions o;
  o.source_fps = 30;
  o.target_fps = static_cast<double>(target.size()) / T;
  o.target_times_s = times;
  const RetimeMap r = retime(source, target, o);
  REQUIRE(r.map.size() == target.size());
  CHECK(r.target_times_s.back() == Approx(times.back() - times.front()));
  const auto truth = [&](int k) { return 30 * warp(times[static_cast<size_t>(k)]); };
  const double real = recovered(r, truth, "source->VFR target, real times");
  CHECK(real >= 0.95);
  // Monotonic; a dropped frame is a step of two source frames (three where the warp runs fast).
  for (size_t k = 1; k < r.map.size(); ++k) CHECK((r.map[k] >= r.map[k - 1] && r.map[k] - r.map[k - 1] <= 3));
  // Without its times (frame k at k / average fps, as before) DTW makes up for
  // much of it, but not all (measured 92 % against 99 %).
  RetimeOptions blind = o;
  blind.target_times_s.clear();
  CHECK(recovered(retime(source, target, blind), truth, "source->VFR target, times ignored") < real);
  // Off: the source frame at each target frame's real time.
  o.direction = RetimeDirection::Off;
  const RetimeMap off = retime(source, target, o);
  for (size_t k = 0; k < off.map.size(); ++k) CHECK(std::abs(off.map[k] - 30 * (times[k] - times[0])) <= 0.5 + 1e-9);
}

TEST_CASE("retime off is the identity by time, clamped to the source") {
  std::vector<Eigen::Matrix3Xf> s(50, Eigen::Matrix3Xf::Zero(3, 4)), t(70, Eigen::Matrix3Xf::Zero(3, 4));
  RetimeOptions o;
  o.direction = RetimeDirection::Off;
  const RetimeMap r = retime(s, t, o);
  REQUIRE(r.map.size() == 70);
  for (int k = 0; k < 70; ++k) CHECK(r.map[static_cast<size_t>(k)] == std::min(k, 49));
  o.source_fps = 15;
  const RetimeMap half = retime(s, t, o);
  CHECK(half.map[10] == 5);
  CHECK(half.map[69] == 35);
}

TEST_CASE("retime rejects empty sequences, changing loops and bad rates") {
  const std::vector<Eigen::Matrix3Xf> empty, one(3, Eigen::Matrix3Xf::Zero(3, 4));
  CHECK_THROWS_WITH(retime(empty, one, {}), Catch::StartsWith("retime: source"));
  auto bad = one;
  bad[1] = Eigen::Matrix3Xf::Zero(3, 5);
  CHECK_THROWS_WITH(retime(one, bad, {}), Catch::Contains("changes size"));
  RetimeOptions o;
  o.target_fps = 0;
  CHECK_THROWS_AS(retime(one, one, o), Error);
}

TEST_CASE("Fig. 4 plot: both curves in both panels, map length checked") {
  const int frames = 120;
  const Warp warp{0.2, (frames - 1) / 30.0};
  const FaceModel& m = test::face_model();
  const auto source = lips("canonical", frames, 30, [](double t) { return t; });
  const auto target = lips("id5", frames, 30, warp);
  const RetimeMap r = retime(source, target, {});
  // The lower-lip centre's position in the loop.
  const auto& loop = m.topology().inner_lip_loop;
  const auto at = std::find(loop.begin(), loop.end(), m.topology().lower_lip_centre) - loop.begin();
  std::vector<float> sy, ty;
  for (const auto& f : source) sy.push_back(f(1, at));
  for (const auto& f : target) ty.push_back(f(1, at));
  const cv::Mat img = retime_plot(sy, ty, r);
  REQUIRE(img.size() == cv::Size(960, 540));
  auto count = [&](cv::Rect box, cv::Vec3b colour) {
    int n = 0;
    for (int y = box.y; y < box.y + box.height; ++y)
      for (int x = box.x; x < box.x + box.width; ++x) n += cv::norm(img.at<cv::Vec3b>(y, x), colour, cv::NORM_L1) < 30;
    return n;
  };
  for (cv::Rect panel : {cv::Rect(40, 40, 640, 200), cv::Rect(40, 305, 640, 200)}) {
    CHECK(count(panel, {40, 40, 220}) > 300);  // source, red
    CHECK(count(panel, {200, 90, 20}) > 300);  // target, blue
  }
  CHECK_THROWS_AS(retime_plot(sy, std::vector<float>(ty.begin(), ty.end() - 1), r), Error);
}

namespace {

// The online retime fed `source` at 30 fps (time k / fps), the lag checked after every push.
OnlineRetime run_online(const std::vector<Eigen::Matrix3Xf>& source, const std::vector<Eigen::Matrix3Xf>& target,
                        const RetimeOptions& o, double source_fps, int horizon, int* worst_lag = nullptr,
                        std::vector<size_t>* ready_after = nullptr, double origin = 0) {
  OnlineRetime online(target, o, source_fps, horizon);
  int lag = 0;
  for (size_t k = 0; k < source.size(); ++k) {
    online.push(source[k], origin + static_cast<double>(k) / source_fps);
    lag = std::max(lag, online.lag_samples());
    if (ready_after) ready_after->push_back(online.ready());
  }
  online.finish();
  if (worst_lag) *worst_lag = lag;
  return online;
}

}  // namespace

TEST_CASE("online retime: a take shorter than its horizon gives the whole-clip map exactly") {
  const double fps = 30;
  const Warp warp{0.2, 89 / fps};
  const auto source = lips("canonical", 90, fps, [](double t) { return t; });
  const auto target = lips("id5", 90, fps, warp);
  const RetimeMap whole = retime(source, target, {});
  // The source's average rate as retime() finds it from the frame times k / fps.
  const OnlineRetime online = run_online(source, target, {}, 89 / (89 / fps), 200);
  REQUIRE(online.finished());
  REQUIRE(online.ready() == target.size());
  CHECK(online.map().map == whole.map);
  CHECK(online.map().path == whole.path);
  CHECK(online.map().cost == Approx(whole.cost).epsilon(1e-12));
  for (size_t k = 0; k < whole.smooth.size(); ++k) CHECK(online.map().smooth[k] == Approx(whole.smooth[k]).margin(1e-9));
}

TEST_CASE("online retime: with a fixed horizon it follows the whole-clip path away from the window and lags by at most the horizon") {
  const int frames = 300;
  const double fps = 30;
  const Warp warp{0.3, (frames - 1) / fps};
  const auto source = lips("canonical", frames, fps, [](double t) { return t; });
  const auto target = lips("id5", frames, fps, warp);
  const RetimeMap whole = retime(source, target, {});
  for (int horizon : {5, 10, 20}) {
    int lag = 0;
    std::vector<size_t> ready;
    const OnlineRetime online = run_online(source, target, {}, fps, horizon, &lag, &ready, 7.0);  // any origin
    const RetimeMap& r = online.map();
    REQUIRE(r.map.size() == whole.map.size());
    // The committed path never trails the newest source sample by more than the horizon.
    CHECK(lag <= horizon);
    // Frames are handed out with a bounded lag behind the source: the horizon,
    // the low-pass's reach (3σ = 9 samples) and the warp's largest lead (0.3 s · 2π/T · … ≤ 9 frames).
    size_t worst_behind = 0;
    for (size_t k = 0; k < ready.size(); ++k) {
      // The source is at time k / fps; target frame j shows the source at warp(j / fps).
      size_t due = 0;
      while (due < whole.map.size() && fps * warp(static_cast<double>(due) / fps) <= static_cast<double>(k)) ++due;
      if (due > ready[k]) worst_behind = std::max(worst_behind, due - ready[k]);
    }
    INFO("horizon " << horizon << ": target frames due but not ready, worst " << worst_behind);
    CHECK(worst_behind <= static_cast<size_t>(horizon + 9 + 9 + 3));
    // The same map away from the end's last window; the raw path the same on most of its cells.
    int same = 0, near = 0, compared = 0;
    for (size_t k = 0; k < r.map.size(); ++k) {
      ++compared;
      same += r.map[k] == whole.map[k];
      near += std::abs(r.map[k] - whole.map[k]) <= 1;
    }
    WARN("horizon " << horizon << " samples: map equal on " << same << " / " << compared << " frames, within 1 on "
                    << near << ", worst lag " << lag << " samples, worst frames due and not ready " << worst_behind);
    CHECK(same >= 0.95 * compared);
    CHECK(near == compared);
    check_smooth_map(r, frames);
  }
}

TEST_CASE("online retime off: the source frame at the target frame's time, ready as soon as the source reaches it") {
  const auto source = lips("canonical", 60, 30, [](double t) { return t; });
  const auto target = lips("id5", 50, 25, [](double t) { return t; });
  RetimeOptions o;
  o.direction = RetimeDirection::Off;
  o.source_fps = 30;
  o.target_fps = 25;
  const RetimeMap whole = retime(source, target, o);
  std::vector<size_t> ready;
  const OnlineRetime online = run_online(source, target, o, 30, 10, nullptr, &ready);
  CHECK(online.map().map == whole.map);
  CHECK(ready[30] >= 25);  // at 1 s of source, the target's first second
}

TEST_CASE("online retime refuses target->source, frames after finish and times that go back") {
  const auto a = lips("canonical", 10, 30, [](double t) { return t; });
  RetimeOptions o;
  o.direction = RetimeDirection::TargetToSource;
  CHECK_THROWS_AS(OnlineRetime(a, o, 30, 10), Error);
  OnlineRetime online(a, {}, 30, 10);
  online.push(a[0], 1.0);
  CHECK_THROWS_AS(online.push(a[1], 1.0), Error);
  online.finish();
  CHECK_THROWS_AS(online.push(a[1], 2.0), Error);
  CHECK_THROWS_AS(OnlineRetime(a, {}, 30, 0), Error);
}
