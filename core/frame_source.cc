#include "core/frame_source.h"

namespace nrt {

Status SkipTo(FrameSource& source, int frame_index) {
  Frame frame;
  for (int k = 0; k < frame_index; ++k) {
    NRT_ASSIGN_OR_RETURN(const bool got, source.Next(&frame));
    if (!got) {
      return OutOfRange(source.info().path + ": frame " + std::to_string(frame_index) +
                        " is past the end (the source has " + std::to_string(k) + " frames)");
    }
  }
  return Status::Ok();
}

}  // namespace nrt
