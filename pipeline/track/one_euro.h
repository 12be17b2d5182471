// The One-Euro filter (Casiez, Roussel, Vogel 2012) on a vector signal: a
// first-order low-pass whose cut-off rises with the signal's speed, so a still
// face is held steady (low cut-off kills jitter) and a moving one is followed
// without lag (high cut-off). Internal to fb_track.
#pragma once

#include <cmath>

#include <Eigen/Core>

namespace facebooth::track_detail {

class OneEuro {
 public:
  OneEuro(double min_cutoff = 1.0, double beta = 0.0, double d_cutoff = 1.0)
      : min_cutoff_(min_cutoff), beta_(beta), d_cutoff_(d_cutoff) {}

  void reset() { primed_ = false; }
  bool primed() const { return primed_; }

  // `speed_scale` turns the derivative into the filter's units (e.g. 1/face size).
  Eigen::VectorXd operator()(const Eigen::VectorXd& x, double dt, double speed_scale = 1.0) {
    if (!primed_ || x.size() != x_.size() || !(dt > 0)) {
      x_ = x;
      dx_ = Eigen::VectorXd::Zero(x.size());
      primed_ = true;
      return x_;
    }
    const Eigen::VectorXd dx = (x - x_) / dt;
    dx_ += alpha(d_cutoff_, dt) * (dx - dx_);
    const double cutoff = min_cutoff_ + beta_ * dx_.norm() * speed_scale;
    x_ += alpha(cutoff, dt) * (x - x_);
    return x_;
  }

 private:
  static double alpha(double cutoff, double dt) {
    const double tau = 1.0 / (2.0 * M_PI * cutoff);
    return 1.0 / (1.0 + tau / dt);
  }
  double min_cutoff_, beta_, d_cutoff_;
  bool primed_ = false;
  Eigen::VectorXd x_, dx_;
};

}  // namespace facebooth::track_detail
