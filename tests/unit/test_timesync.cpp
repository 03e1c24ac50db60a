// Minimum-delay clock fit: recovers a known offset and drift under one-sided random delays with
// queueing spikes, flags fits that are too short or too noisy.
#include <catch2/catch.hpp>

#include <random>

#include "rig/timesync/clock_fit.hpp"

using rig::timesync::fit_min_delay;

TEST_CASE("offset and drift are recovered from one-sided delays with spikes") {
  std::mt19937 rng(3);
  std::exponential_distribution<double> jitter(1 / 0.0004);  // 0.4 ms mean queueing
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<double> d, h;
  const double offset = 12.5, drift = 40e-6, min_delay = 0.0011;
  for (int i = 0; i < 2000; ++i) {
    const double t = i * 0.005;
    double delay = min_delay + jitter(rng);
    if (u(rng) < 0.02) delay += 0.03;  // occasional 30 ms stall
    d.push_back(t);
    h.push_back(offset + (1 + drift) * t + delay);
  }
  const auto f = fit_min_delay(d, h);
  CHECK(f.drift == Approx(drift).margin(2e-6));
  CHECK(f.to_host(5.0) == Approx(offset + (1 + drift) * 5.0 + min_delay).margin(1e-4));
  CHECK_FALSE(f.poor);
  CHECK(f.residual_max_s > 0.03);  // the stalls show in the residuals, not in the fit
}

TEST_CASE("too few samples or a noisy link make the fit poor") {
  CHECK(fit_min_delay({0, 1, 2}, {5, 6, 7}).poor);
  std::vector<double> d, h;
  std::mt19937 rng(1);
  std::exponential_distribution<double> big(1 / 0.05);
  for (int i = 0; i < 100; ++i) {
    d.push_back(i * 0.1);
    h.push_back(i * 0.1 + big(rng));
  }
  CHECK(fit_min_delay(d, h).poor);
}

TEST_CASE("the tracker keeps bounded minima and converges on the drift") {
  rig::timesync::ClockTracker t(0.25, 60);
  std::mt19937 rng(5);
  std::exponential_distribution<double> jitter(1 / 0.002);
  for (int i = 0; i < 40000; ++i) {  // 200 s at 200 Hz, far longer than the window
    const double d = i * 0.005;
    t.add(d, 3.0 + (1 - 25e-6) * d + 0.001 + jitter(rng));
  }
  CHECK(t.buckets() <= 241u);  // the window, not the run, sets the memory
  const auto f = t.fit();
  CHECK(f.drift == Approx(-25e-6).margin(2e-6));
  CHECK_FALSE(f.poor);
}

TEST_CASE("a stretch where the host was late neither tilts the drift nor counts as jitter") {
  // 60 s at 50 Hz; for 15 s near the end every sample arrives 80–150 ms late (a starved reader).
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> late(0.08, 0.15);
  std::exponential_distribution<double> jitter(1 / 0.0003);
  std::vector<double> d, h;
  const double drift = -40e-6;
  for (int i = 0; i < 3000; ++i) {
    const double t = i * 0.02;
    const bool starved = t > 40 && t < 55;
    d.push_back(t);
    h.push_back(7.0 + (1 + drift) * t + 0.001 + jitter(rng) + (starved ? late(rng) : 0.0));
  }
  const auto f = fit_min_delay(d, h);
  CHECK(f.drift == Approx(drift).margin(2e-6));
  CHECK(f.to_host(50.0) == Approx(7.0 + (1 + drift) * 50.0 + 0.001).margin(2e-4));
  CHECK(f.used < f.n);              // the late stretch is left out of the fit …
  CHECK(f.residual_rms_s < 0.001);  // … and of the jitter figure
  CHECK(f.residual_max_s > 0.08);   // but the longest delay is still reported
  CHECK_FALSE(f.poor);
}

TEST_CASE("an impossible drift makes the fit poor") {
  std::vector<double> d, h;
  for (int i = 0; i < 100; ++i) {
    d.push_back(i * 0.1);
    h.push_back(i * 0.1 * 1.01);  // 10 000 ppm: no crystal clock drifts like that
  }
  CHECK(fit_min_delay(d, h).poor);
}
