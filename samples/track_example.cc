// The smallest use of nrt's public headers: open a video, detect the lattice from one marked
// texton in frame 0, track it through the shot and write nrt-lattice v1.
//
//   build/bin/nrt-track-example VIDEO "x0,y0,x1,y1,x2,y2" OUT.json
#include <cstdio>
#include <sstream>

#include "core/color.h"
#include "core/lattice_io.h"
#include "core/lattice_tracker.h"
#include "editing/media.h"

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: %s VIDEO x0,y0,x1,y1,x2,y2 OUT.json\n", argv[0]);
    return 2;
  }
  nrt::TextonPoints points;
  std::stringstream list(argv[2]);
  char comma = 0;
  list >> points[0].x >> comma >> points[0].y >> comma >> points[1].x >> comma >> points[1].y >>
      comma >> points[2].x >> comma >> points[2].y;
  if (!list) {
    std::fprintf(stderr, "%s: bad texton points\n", argv[2]);
    return 2;
  }

  auto source = nrt::OpenFrameSource(argv[1]);
  if (!source.ok()) {
    std::fprintf(stderr, "%s\n", source.status().message().c_str());
    return 1;
  }
  const nrt::SourceInfo info = (*source)->info();
  nrt::Frame frame;
  auto got = (*source)->Next(&frame);
  if (!got.ok() || !*got) {
    std::fprintf(stderr, "%s: no first frame\n", argv[1]);
    return 1;
  }
  auto tracker = nrt::LatticeTracker::Create(nrt::RgbToGrayFloat(frame.rgb, info.transfer),
                                             points, nrt::TrackerOptions());
  if (!tracker.ok()) {
    std::fprintf(stderr, "%s\n", tracker.status().message().c_str());
    return 1;
  }
  nrt::LatticeSequence out;
  out.width = info.width;
  out.height = info.height;
  out.fps = info.frame_rate.ToDouble();
  out.frames.push_back((*tracker)->first());
  while (true) {
    got = (*source)->Next(&frame);
    if (!got.ok()) {
      std::fprintf(stderr, "%s\n", got.status().message().c_str());
      return 1;
    }
    if (!*got) break;
    auto lattice = (*tracker)->Track(nrt::RgbToGrayFloat(frame.rgb, info.transfer));
    if (!lattice.ok()) return 1;
    lattice->frame_index = frame.index;
    out.frames.push_back(*lattice);
  }
  const nrt::Status written = nrt::WriteLatticeFile(argv[3], out);
  if (!written.ok()) {
    std::fprintf(stderr, "%s\n", written.message().c_str());
    return 1;
  }
  std::printf("%zu frames, %zu textons in frame 0 -> %s\n", out.frames.size(),
              out.frames[0].textons.size(), argv[3]);
  return 0;
}
