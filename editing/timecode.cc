// Timecode arithmetic through libavutil, which knows drop-frame counting.
extern "C" {
#include <libavutil/timecode.h>
}

#include <string>

#include "editing/libav_util.h"
#include "editing/media.h"

namespace nrt {

std::string TimecodeAfter(const std::string& start, Rational rate, int frames) {
  if (start.empty() || rate.num <= 0 || rate.den <= 0 || frames < 0) return "";
  libav::InitLogging();  // A timecode libavutil cannot read is "", not a line on stderr.
  AVTimecode tc;
  if (av_timecode_init_from_string(&tc, AVRational{rate.num, rate.den}, start.c_str(), nullptr) < 0) {
    return "";
  }
  tc.flags |= AV_TIMECODE_FLAG_24HOURSMAX;
  char text[AV_TIMECODE_STR_SIZE];
  return av_timecode_make_string(&tc, text, frames);
}

}  // namespace nrt
