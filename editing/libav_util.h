// Private to editing/: RAII owners for libav objects and error formatting.
#pragma once

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/frame.h>
#include <libswscale/swscale.h>
}

#include <memory>
#include <string>

#include "core/status.h"

namespace nrt::libav {

struct InputContextDeleter {
  void operator()(AVFormatContext* ctx) const { avformat_close_input(&ctx); }
};
// An output context owns its AVIOContext once opened (closed by the deleter).
struct OutputContextDeleter {
  void operator()(AVFormatContext* ctx) const {
    if (ctx == nullptr) return;
    if (!(ctx->oformat->flags & AVFMT_NOFILE) && ctx->pb != nullptr) avio_closep(&ctx->pb);
    avformat_free_context(ctx);
  }
};
struct CodecContextDeleter {
  void operator()(AVCodecContext* ctx) const { avcodec_free_context(&ctx); }
};
struct FrameDeleter {
  void operator()(AVFrame* frame) const { av_frame_free(&frame); }
};
struct PacketDeleter {
  void operator()(AVPacket* packet) const { av_packet_free(&packet); }
};
struct SwsDeleter {
  void operator()(SwsContext* ctx) const { sws_freeContext(ctx); }
};

using InputContextPtr = std::unique_ptr<AVFormatContext, InputContextDeleter>;
using OutputContextPtr = std::unique_ptr<AVFormatContext, OutputContextDeleter>;
using CodecContextPtr = std::unique_ptr<AVCodecContext, CodecContextDeleter>;
using FramePtr = std::unique_ptr<AVFrame, FrameDeleter>;
using PacketPtr = std::unique_ptr<AVPacket, PacketDeleter>;
using SwsPtr = std::unique_ptr<SwsContext, SwsDeleter>;

// Silences libav's own logging (the library never prints) while remembering the last error-level
// message, so that Status messages can say what libav saw ("moov atom not found"). Idempotent.
void InitLogging();

// "Invalid data found when processing input", plus libav's last logged error when it adds detail.
std::string ErrorString(int errnum);

// Opens `path` for demuxing and reads stream info. Errors name the file: NotFound for a missing
// file, CorruptData for something libav cannot demux ("x.mp4: not a media file (...)").
StatusOr<InputContextPtr> OpenInput(const std::string& path);

}  // namespace nrt::libav
