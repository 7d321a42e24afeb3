// The editing stage alone at 1920x1080, as nrt-replace runs it per frame
// (cli/editing_session.cc): geometry smoothing and the editor's set-up amortised over the shot,
// then per frame PatchEditor::Observe, CompositeLayers::Restart and PatchEditor::Render
// (deformation field, temporally smoothed lighting, compositing with the occluder test). No
// decode, colour conversion or encode. One iteration is one pass over the shot, a fresh editor
// as nrt-replace makes per shot: 48 frames (1.6 s) of a sheet waving with a period of 8
// frames, so 8 frames of pixels are rendered once and the shot cycles through them.
//
// Counters: ms_per_frame, the wall time of all of the above per frame (the real-time target is
// 33 ms); best_ms_per_frame, the same over the fastest pass of the shot (on a shared host the
// mean carries the other tenants' load; the best pass is the steadier figure);
// edit_ms_per_frame, the editor's own stage timings as nrt-replace reports them (field_ms +
// lighting_ms + composite_ms); layers_ms, CompositeLayers::Restart (the aux layers' reset: the
// frame's copy into rgb is made by the compositing, in composite_ms); smoothing_ms, the amortised
// geometry smoothing and set-up; reference_ms, the reference texton that the first frame's
// Observe takes once per shot, amortised over the shot (a longer shot spreads it thinner; it is
// in ms_per_frame, not in edit_ms_per_frame); cpu_ms_per_frame, the process's CPU time per frame
// over all threads (steadier than wall time on a shared machine). exr_layers:0 composites the
// RGB layer alone (nrt-replace writing an MP4), exr_layers:1 also the matte, shading and ST
// layers (EXR output).
//
//   build/bin/editing_benchmark --benchmark_filter=BM_EditFrame1080p
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <limits>

#include <opencv2/core.hpp>

#include "core/color.h"
#include "core/lattice.h"
#include "editing/deformation_field.h"
#include "editing/field_smoothing.h"
#include "editing/lattice_texture.h"
#include "editing/patch_editor.h"

namespace nrt {
namespace {

// kFrames distinct frames of pixels (one period of the wave), a shot of kShotFrames.
constexpr int kWidth = 1920, kHeight = 1080, kFrames = 8, kShotFrames = 48;
constexpr double kTextonPx = 40;

// The wave's phases at frame f: one period every kFrames frames (up to about 4 px a frame).
double PhaseX(int f) { return 2 * M_PI * f / kFrames; }
double PhaseY(int f) { return 2 * M_PI * f / kFrames + 1.0; }

// A waving checker sheet covering most of the frame, in linear light, and its exact lattice.
cv::Point2d Wave(double a, double b, int f) {
  return cv::Point2d(160 + kTextonPx * a + 6 * std::sin(0.35 * b + PhaseX(f)),
                     100 + kTextonPx * b + 5 * std::sin(0.3 * a + PhaseY(f)));
}

struct Shot {
  LatticeSequence lattices;  // kShotFrames frames.
  std::vector<cv::Mat> frames;  // kFrames; frame f of the shot is frames[f % kFrames].
  const cv::Mat& Frame(int f) const { return frames[f % kFrames]; }
};

Shot MakeShot() {
  Shot s;
  s.lattices.width = kWidth;
  s.lattices.height = kHeight;
  const int ni = 38, nj = 21;
  for (int f = 0; f < kShotFrames; ++f) {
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
    if (f >= kFrames) continue;  // The same pixels as frame f % kFrames.
    cv::Mat frame(kHeight, kWidth, CV_32FC3, cv::Scalar(0.2, 0.2, 0.2));
    for (int y = 0; y < kHeight; ++y) {
      for (int x = 0; x < kWidth; ++x) {
        // Approximate inverse (the wave is small): good enough for a benchmark's pixels.
        const double a = (x - 160 - 6 * std::sin(0.35 * ((y - 100) / kTextonPx) + PhaseX(f))) / kTextonPx;
        const double b = (y - 100 - 5 * std::sin(0.3 * a + PhaseY(f))) / kTextonPx;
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
  using Clock = std::chrono::steady_clock;
  auto ms = [](Clock::time_point a, Clock::time_point b) {
    return std::chrono::duration<double, std::milli>(b - a).count();
  };
  auto cpu_ms = [] {
    timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
  };
  int64_t frames = 0;
  double cpu_total_ms = 0;
  double total_ms = 0, field_ms = 0, lighting_ms = 0, composite_ms = 0, layers_ms = 0, smoothing_ms = 0;
  double reference_ms = 0;
  double best_ms_per_frame = std::numeric_limits<double>::infinity();
  for (auto _ : state) {
    // A fresh editor per pass of the shot (its window state), as nrt-replace makes per shot.
    const auto start = Clock::now();
    const double cpu_start = cpu_ms();
    auto smoothed = SmoothLatticeSequence(shot.lattices, GeometrySmoothingOptions());
    auto editor = PatchEditor::Create(*smoothed, *texture, options);
    if (!editor.ok()) state.SkipWithError("create");
    smoothing_ms += ms(start, Clock::now());
    CompositeLayers layers;  // Reused across frames, as nrt-replace does.
    layers.aux = state.range(0) != 0;
    auto render = [&](int f) {
      const auto t0 = Clock::now();
      layers.Restart(shot.Frame(f));
      layers_ms += ms(t0, Clock::now());
      if (!(*editor)->Render(f, shot.Frame(f), kShotFrames - 1, &layers).ok()) state.SkipWithError("render");
      layers.Settle();
      benchmark::DoNotOptimize(layers.rgb.data);
      ++frames;
    };
    // Render each frame once its lighting window is observed, as nrt-replace does.
    const int radius = (*editor)->lighting_radius();
    int next = 0;
    for (int f = 0; f < kShotFrames; ++f) {
      if (!(*editor)->Observe(f, shot.Frame(f)).ok()) state.SkipWithError("observe");
      for (; next + radius <= f; ++next) render(next);
    }
    for (; next < kShotFrames; ++next) render(next);
    const double pass_ms = ms(start, Clock::now());
    total_ms += pass_ms;
    best_ms_per_frame = std::min(best_ms_per_frame, pass_ms / kShotFrames);
    cpu_total_ms += cpu_ms() - cpu_start;
    const PatchEditorStats& st = (*editor)->stats();
    field_ms += st.field_ms;
    lighting_ms += st.lighting_ms;
    composite_ms += st.composite_ms;
    reference_ms += st.reference_ms;
  }
  state.counters["frames"] = static_cast<double>(frames);
  state.counters["ms_per_frame"] = total_ms / frames;
  state.counters["best_ms_per_frame"] = best_ms_per_frame;
  state.counters["cpu_ms_per_frame"] = cpu_total_ms / frames;
  state.counters["field_ms"] = field_ms / frames;
  state.counters["lighting_ms"] = lighting_ms / frames;
  state.counters["composite_ms"] = composite_ms / frames;
  state.counters["layers_ms"] = layers_ms / frames;
  state.counters["smoothing_ms"] = smoothing_ms / frames;
  state.counters["reference_ms"] = reference_ms / frames;
  state.counters["edit_ms_per_frame"] = (field_ms + lighting_ms + composite_ms) / frames;
}
BENCHMARK(BM_EditFrame1080p)->ArgName("exr_layers")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(5);

// Fresh layers (a copy of the frame and four neutral layers), and the same reused in place
// after a composite touched most of the frame, as nrt-replace does per frame.
void BM_CompositeLayersStart1080p(benchmark::State& state) {
  const cv::Mat frame(kHeight, kWidth, CV_32FC3, cv::Scalar(0.2, 0.3, 0.4));
  for (auto _ : state) {
    CompositeLayers layers = CompositeLayers::Start(frame);
    benchmark::DoNotOptimize(layers.rgb.data);
  }
}
BENCHMARK(BM_CompositeLayersStart1080p)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_CompositeLayersRestart1080p(benchmark::State& state) {
  const cv::Mat frame(kHeight, kWidth, CV_32FC3, cv::Scalar(0.2, 0.3, 0.4));
  CompositeLayers layers = CompositeLayers::Start(frame);
  for (auto _ : state) {
    layers.touched = cv::Rect(160, 100, 1600, 880);  // The benchmark shot's pattern.
    layers.Restart(frame);
    layers.Settle();  // The copy a frame with no patch on it pays.
    benchmark::DoNotOptimize(layers.rgb.data);
  }
}
BENCHMARK(BM_CompositeLayersRestart1080p)->Unit(benchmark::kMillisecond)->UseRealTime();

// The deformation field alone (the rasteriser and the coverage matte), reusing its buffers
// across frames as PatchEditor::Render does; serial (threads:1) and on OpenCV's pool (0).
void BM_DeformationField1080p(benchmark::State& state) {
  static const Shot shot = MakeShot();
  std::vector<LatticeSurface> surfaces;
  for (const Lattice& l : shot.lattices.frames) {
    surfaces.push_back(*LatticeSurface::Create(l, shot.lattices.coupling, DeformationFieldOptions()));
  }
  DeformationFieldOptions options;
  options.num_threads = static_cast<int>(state.range(0));
  DeformationField field;
  size_t f = 0;
  for (auto _ : state) {
    ComputeDeformationField(surfaces[f++ % surfaces.size()], cv::Size(kWidth, kHeight), options, &field);
    benchmark::DoNotOptimize(field.ab.data);
  }
}
BENCHMARK(BM_DeformationField1080p)->ArgName("threads")->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond)->UseRealTime();

// PatchEditor::Observe alone, past the first frame (the median texton is taken once): the
// lattice's surface, its textons sampled onto the lighting canvas and the lighting observation
// (the fits' blurs).
void BM_ObserveLighting1080p(benchmark::State& state) {
  static const Shot shot = MakeShot();
  cv::Mat tile(16, 16, CV_32FC3, cv::Scalar(0.5, 0.5, 0.5));
  auto texture = LatticeTexture::Create(tile, TexturePlacement());
  auto editor = PatchEditor::Create(shot.lattices, *texture, PatchEditorOptions());
  if (!editor.ok() || !(*editor)->Observe(0, shot.frames[0]).ok()) state.SkipWithError("observe");
  int f = 0;
  for (auto _ : state) {
    f = f % (kFrames - 1) + 1;
    if (!(*editor)->Observe(f, shot.frames[f]).ok()) state.SkipWithError("observe");
  }
}
BENCHMARK(BM_ObserveLighting1080p)->Unit(benchmark::kMillisecond)->UseRealTime();

// nrt-replace's per-frame colour conversions at 1080p: the decoded frame to linear light, and
// the composite back to display encoding for the MP4.
void BM_SrgbToLinear1080p(benchmark::State& state) {
  cv::Mat encoded(kHeight, kWidth, CV_32FC3);
  cv::randu(encoded, 0.0, 1.0);
  for (auto _ : state) benchmark::DoNotOptimize(SrgbToLinear(encoded).data);
}
BENCHMARK(BM_SrgbToLinear1080p)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_LinearToSrgb1080p(benchmark::State& state) {
  cv::Mat linear(kHeight, kWidth, CV_32FC3);
  cv::randu(linear, 0.0, 1.0);
  for (auto _ : state) benchmark::DoNotOptimize(LinearToSrgb(linear).data);
}
BENCHMARK(BM_LinearToSrgb1080p)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_GeometrySmoothing(benchmark::State& state) {
  static const Shot shot = MakeShot();
  for (auto _ : state) {
    auto smoothed = SmoothLatticeSequence(shot.lattices, GeometrySmoothingOptions());
    benchmark::DoNotOptimize(smoothed.ok());
  }
  state.counters["frames"] = kShotFrames;
}
BENCHMARK(BM_GeometrySmoothing)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace nrt

BENCHMARK_MAIN();
