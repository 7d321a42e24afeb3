// The editing stage alone at 1920x1080: deformation field, lighting field (observation and
// temporally smoothed solve), compositing with the occluder test, and the geometry smoothing
// amortised per frame. No decode or encode. Report: ms/frame ("real_time" per iteration).
//
//   build/bin/editing_benchmark --benchmark_min_time=2
#include <benchmark/benchmark.h>

#include <cmath>

#include <opencv2/core.hpp>

#include "core/lattice.h"
#include "editing/field_smoothing.h"
#include "editing/lattice_texture.h"
#include "editing/patch_editor.h"

namespace nrt {
namespace {

constexpr int kWidth = 1920, kHeight = 1080, kFrames = 8;
constexpr double kTextonPx = 40;

// A waving checker sheet covering most of the frame, in linear light, and its exact lattice.
cv::Point2d Wave(double a, double b, int f) {
  return cv::Point2d(160 + kTextonPx * a + 6 * std::sin(0.35 * b + 0.2 * f),
                     100 + kTextonPx * b + 5 * std::sin(0.3 * a + 0.15 * f));
}

struct Shot {
  LatticeSequence lattices;
  std::vector<cv::Mat> frames;
};

Shot MakeShot() {
  Shot s;
  s.lattices.width = kWidth;
  s.lattices.height = kHeight;
  const int ni = 38, nj = 21;
  for (int f = 0; f < kFrames; ++f) {
    Lattice l;
    l.frame_index = f;
    for (int j = 0; j < nj; ++j) {
      for (int i = 0; i < ni; ++i) {
        Texton t;
        t.i = i;
        t.j = j;
        t.quad = {Wave(i, j, f), Wave(i + 1, j, f), Wave(i, j + 1, f), Wave(i + 1, j + 1, f)};
        l.textons.push_back(t);
      }
    }
    s.lattices.frames.push_back(l);
    cv::Mat frame(kHeight, kWidth, CV_32FC3, cv::Scalar(0.2, 0.2, 0.2));
    for (int y = 0; y < kHeight; ++y) {
      for (int x = 0; x < kWidth; ++x) {
        // Approximate inverse (the wave is small): good enough for a benchmark's pixels.
        const double a = (x - 160 - 6 * std::sin(0.35 * ((y - 100) / kTextonPx) + 0.2 * f)) / kTextonPx;
        const double b = (y - 100 - 5 * std::sin(0.3 * a + 0.15 * f)) / kTextonPx;
        if (a < 0 || b < 0 || a >= ni || b >= nj) continue;
        const bool dark = (int(std::floor(2 * a)) + int(std::floor(2 * b))) % 2 == 0;
        const float shade = static_cast<float>(0.6 + 0.4 * std::sin(0.002 * x + 0.003 * y));
        frame.at<cv::Vec3f>(y, x) = (dark ? cv::Vec3f(0.04f, 0.05f, 0.1f) : cv::Vec3f(0.8f, 0.75f, 0.65f)) * shade;
      }
    }
    s.frames.push_back(frame);
  }
  return s;
}

void BM_EditFrame1080p(benchmark::State& state) {
  static const Shot shot = MakeShot();
  cv::Mat tile(128, 128, CV_32FC3);
  cv::randu(tile, 0.0, 1.0);
  auto texture = LatticeTexture::Create(tile, TexturePlacement());
  PatchEditorOptions options;
  int f = 0;
  int64_t frames = 0;
  double field_ms = 0, lighting_ms = 0, composite_ms = 0;
  for (auto _ : state) {
    // A fresh editor per pass of the shot (its window state), smoothing amortised over it.
    state.PauseTiming();
    auto smoothed = SmoothLatticeSequence(shot.lattices, GeometrySmoothingOptions());
    auto editor = PatchEditor::Create(*smoothed, *texture, options);
    state.ResumeTiming();
    for (f = 0; f < kFrames; ++f) {
      if (!(*editor)->Observe(f, shot.frames[f]).ok()) state.SkipWithError("observe");
      if (f >= 1) {
        CompositeLayers layers = CompositeLayers::Start(shot.frames[f - 1]);
        if (!(*editor)->Render(f - 1, shot.frames[f - 1], kFrames - 1, &layers).ok()) state.SkipWithError("render");
        benchmark::DoNotOptimize(layers.rgb.data);
        ++frames;
      }
    }
    CompositeLayers layers = CompositeLayers::Start(shot.frames[kFrames - 1]);
    (void)(*editor)->Render(kFrames - 1, shot.frames[kFrames - 1], kFrames - 1, &layers);
    ++frames;
    const PatchEditorStats& st = (*editor)->stats();
    field_ms += st.field_ms;
    lighting_ms += st.lighting_ms;
    composite_ms += st.composite_ms;
  }
  state.counters["frames"] = static_cast<double>(frames);
  state.counters["field_ms"] = field_ms / frames;
  state.counters["lighting_ms"] = lighting_ms / frames;
  state.counters["composite_ms"] = composite_ms / frames;
  state.counters["edit_ms_per_frame"] = (field_ms + lighting_ms + composite_ms) / frames;
}
BENCHMARK(BM_EditFrame1080p)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(3);

void BM_GeometrySmoothing(benchmark::State& state) {
  static const Shot shot = MakeShot();
  for (auto _ : state) {
    auto smoothed = SmoothLatticeSequence(shot.lattices, GeometrySmoothingOptions());
    benchmark::DoNotOptimize(smoothed.ok());
  }
  state.counters["frames"] = kFrames;
}
BENCHMARK(BM_GeometrySmoothing)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace nrt

BENCHMARK_MAIN();
