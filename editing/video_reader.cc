// Video decoding with libav behind FrameSource: demux, decode (with flush at the end), convert the
// stream's Y'CbCr (its own matrix and range) to RGB48 with swscale, then to CV_32FC3 in [0, 1],
// and rotate by the display matrix so frames come out as a player shows them.
#include <cmath>
#include <opencv2/core.hpp>
#include <string>
#include <utility>
#include <vector>

#include "core/frame_source.h"
#include "editing/libav_util.h"
#include "editing/media_internal.h"

extern "C" {
#include <libavutil/display.h>
#include <libavutil/pixdesc.h>
}

namespace nrt::internal {
namespace {

// swscale matrix constant for a stream's colour matrix. Unspecified: BT.601 for SD and BT.709
// for HD, as players do.
int SwsColorspace(AVColorSpace space, int width, int height) {
  switch (space) {
    case AVCOL_SPC_BT709:
      return SWS_CS_ITU709;
    case AVCOL_SPC_BT470BG:
    case AVCOL_SPC_SMPTE170M:
      return SWS_CS_ITU601;
    case AVCOL_SPC_FCC:
      return SWS_CS_FCC;
    case AVCOL_SPC_SMPTE240M:
      return SWS_CS_SMPTE240M;
    case AVCOL_SPC_BT2020_NCL:
    case AVCOL_SPC_BT2020_CL:
      return SWS_CS_BT2020;
    default:
      return (width >= 1280 || height > 576) ? SWS_CS_ITU709 : SWS_CS_ITU601;
  }
}

bool IsFullRangeFormat(AVPixelFormat format) {
  return format == AV_PIX_FMT_YUVJ420P || format == AV_PIX_FMT_YUVJ422P ||
         format == AV_PIX_FMT_YUVJ444P || format == AV_PIX_FMT_YUVJ440P ||
         format == AV_PIX_FMT_YUVJ411P;
}

// Clockwise rotation, in 0/90/180/270, that makes the stored frame look as a player shows it.
int DisplayRotationDeg(const AVStream* stream) {
  size_t size = 0;
  const uint8_t* matrix = av_stream_get_side_data(stream, AV_PKT_DATA_DISPLAYMATRIX, &size);
  if (matrix == nullptr || size < 9 * sizeof(int32_t)) return 0;
  // av_display_rotation_get gives the counter-clockwise angle; players rotate by its negative.
  const double ccw = av_display_rotation_get(reinterpret_cast<const int32_t*>(matrix));
  if (std::isnan(ccw)) return 0;
  int cw = static_cast<int>(std::lround(-ccw / 90.0)) * 90;
  cw %= 360;
  if (cw < 0) cw += 360;
  return cw;
}

class VideoFrameSource final : public FrameSource {
 public:
  explicit VideoFrameSource(std::string path) : path_(std::move(path)) {}

  Status Init();
  const SourceInfo& info() const override { return info_; }
  StatusOr<bool> Next(Frame* frame) override;

 private:
  Status Fail(Status status) {
    error_ = std::move(status);
    return error_;
  }
  Status Convert(const AVFrame& decoded, cv::Mat* rgb);
  StatusOr<int64_t> CountFrames() const;

  std::string path_;
  libav::InputContextPtr format_;
  libav::CodecContextPtr decoder_;
  libav::PacketPtr packet_;
  libav::FramePtr decoded_;
  libav::SwsPtr sws_;
  // What sws_ was made for: source size, format, matrix and range.
  int sws_key_[5] = {-1, -1, -1, -1, -1};

  AVStream* stream_ = nullptr;
  int stream_index_ = -1;
  int stored_width_ = 0;
  int stored_height_ = 0;
  SourceInfo info_;

  int next_index_ = 0;
  int64_t last_pts_ = AV_NOPTS_VALUE;
  int64_t frame_duration_ = 1;  // In time_base units, for frames without timestamps.
  int64_t start_pts_ = 0;
  bool draining_ = false;
  bool ended_ = false;
  Status error_;          // Sticky: once set, Next returns it.
  Status pending_error_;  // A demux error, reported once the decoder is drained.
};

StatusOr<int64_t> VideoFrameSource::CountFrames() const {
  // A demux pass without decoding: every non-discarded packet of the stream is one frame.
  AVFormatContext* raw = nullptr;
  if (avformat_open_input(&raw, path_.c_str(), nullptr, nullptr) < 0) return int64_t{-1};
  libav::InputContextPtr ctx(raw);
  libav::PacketPtr packet(av_packet_alloc());
  if (!packet) return Internal(path_ + ": out of memory");
  int64_t count = 0;
  while (av_read_frame(ctx.get(), packet.get()) >= 0) {
    if (packet->stream_index == stream_index_ && !(packet->flags & AV_PKT_FLAG_DISCARD)) ++count;
    av_packet_unref(packet.get());
  }
  return count;
}

Status VideoFrameSource::Init() {
  NRT_ASSIGN_OR_RETURN(format_, libav::OpenInput(path_));
  const AVCodec* codec = nullptr;
  stream_index_ = av_find_best_stream(format_.get(), AVMEDIA_TYPE_VIDEO, -1, -1, &codec, 0);
  if (stream_index_ == AVERROR_STREAM_NOT_FOUND) return NotFound(path_ + ": no video stream");
  if (stream_index_ < 0 || codec == nullptr) {
    return Unsupported(path_ + ": no decoder for the video stream");
  }
  stream_ = format_->streams[stream_index_];
  const AVCodecParameters* par = stream_->codecpar;
  if (par->width <= 0 || par->height <= 0) {
    return CorruptData(path_ + ": video stream has no frame size");
  }

  decoder_.reset(avcodec_alloc_context3(codec));
  if (!decoder_) return Internal(path_ + ": out of memory");
  int err = avcodec_parameters_to_context(decoder_.get(), par);
  if (err < 0) return Internal(path_ + ": " + libav::ErrorString(err));
  decoder_->pkt_timebase = stream_->time_base;
  decoder_->thread_count = 0;  // Let libavcodec pick.
  err = avcodec_open2(decoder_.get(), codec, nullptr);
  if (err < 0) {
    return Unsupported(path_ + ": cannot open the " + codec->name + " decoder (" +
                       libav::ErrorString(err) + ")");
  }
  packet_.reset(av_packet_alloc());
  decoded_.reset(av_frame_alloc());
  if (!packet_ || !decoded_) return Internal(path_ + ": out of memory");

  stored_width_ = par->width;
  stored_height_ = par->height;
  info_.path = path_;
  info_.rotation_deg = DisplayRotationDeg(stream_);
  const bool swap = info_.rotation_deg == 90 || info_.rotation_deg == 270;
  info_.width = swap ? stored_height_ : stored_width_;
  info_.height = swap ? stored_width_ : stored_height_;
  const AVRational rate = av_guess_frame_rate(format_.get(), stream_, nullptr);
  info_.frame_rate = rate.num > 0 && rate.den > 0 ? Rational{rate.num, rate.den} : Rational{};
  info_.time_base = {stream_->time_base.num, stream_->time_base.den};
  const AVRational sar = av_guess_sample_aspect_ratio(format_.get(), stream_, nullptr);
  if (sar.num > 0 && sar.den > 0) {
    // A quarter turn swaps the pixel's sides too.
    info_.sample_aspect_ratio = swap ? Rational{sar.den, sar.num} : Rational{sar.num, sar.den};
  }
  if (rate.num > 0 && rate.den > 0) {
    frame_duration_ = std::max<int64_t>(1, av_rescale_q(1, av_inv_q(rate), stream_->time_base));
  }
  start_pts_ = stream_->start_time != AV_NOPTS_VALUE ? stream_->start_time : 0;
  const auto format = static_cast<AVPixelFormat>(par->format);
  const AVPixFmtDescriptor* desc = av_pix_fmt_desc_get(format);
  info_.bit_depth = desc != nullptr ? desc->comp[0].depth : 8;
  info_.transfer = Transfer::kSrgb;
  info_.has_audio = av_find_best_stream(format_.get(), AVMEDIA_TYPE_AUDIO, -1, -1, nullptr, 0) >= 0;
  // The start timecode: on the video stream, the container, or a timecode (tmcd) track.
  std::vector<const AVDictionary*> tagged = {stream_->metadata, format_->metadata};
  for (unsigned k = 0; k < format_->nb_streams; ++k) tagged.push_back(format_->streams[k]->metadata);
  for (const AVDictionary* tags : tagged) {
    const AVDictionaryEntry* tc = av_dict_get(tags, "timecode", nullptr, 0);
    if (tc != nullptr && tc->value != nullptr && tc->value[0] != '\0') {
      info_.timecode = tc->value;
      break;
    }
  }
  const bool full_range = par->color_range == AVCOL_RANGE_JPEG || IsFullRangeFormat(format);
  const int cs = SwsColorspace(par->color_space, stored_width_, stored_height_);
  const char* cs_name = cs == SWS_CS_ITU709   ? "bt709"
                        : cs == SWS_CS_BT2020 ? "bt2020"
                        : cs == SWS_CS_ITU601 ? "bt601"
                                              : av_color_space_name(par->color_space);
  info_.description = std::string(codec->name) + " " + (desc != nullptr ? desc->name : "unknown") +
                      " " + (cs_name != nullptr ? cs_name : "?") +
                      (par->color_space == AVCOL_SPC_UNSPECIFIED ? "(assumed)" : "") + "/" +
                      (full_range ? "pc" : "tv") + " " + std::to_string(stored_width_) + "x" +
                      std::to_string(stored_height_);
  if (info_.rotation_deg != 0) {
    info_.description += " rotated " + std::to_string(info_.rotation_deg);
  }
  NRT_ASSIGN_OR_RETURN(info_.frame_count, CountFrames());
  return Status::Ok();
}

Status VideoFrameSource::Convert(const AVFrame& decoded, cv::Mat* rgb) {
  const auto format = static_cast<AVPixelFormat>(decoded.format);
  const AVColorSpace space =
      decoded.colorspace != AVCOL_SPC_UNSPECIFIED ? decoded.colorspace : decoder_->colorspace;
  const AVColorRange range =
      decoded.color_range != AVCOL_RANGE_UNSPECIFIED ? decoded.color_range : decoder_->color_range;
  const int full_range = (range == AVCOL_RANGE_JPEG || IsFullRangeFormat(format)) ? 1 : 0;
  const int cs = SwsColorspace(space, stored_width_, stored_height_);
  const int key[5] = {decoded.width, decoded.height, decoded.format, cs, full_range};
  if (!sws_ || !std::equal(key, key + 5, sws_key_)) {
    sws_.reset(sws_getContext(decoded.width,
                              decoded.height,
                              format,
                              stored_width_,
                              stored_height_,
                              AV_PIX_FMT_RGB48,
                              SWS_BICUBIC | SWS_ACCURATE_RND | SWS_FULL_CHR_H_INT,
                              nullptr,
                              nullptr,
                              nullptr));
    if (!sws_) {
      const char* name = av_get_pix_fmt_name(format);
      return Unsupported(path_ + ": cannot convert pixel format " +
                         (name != nullptr ? name : "unknown") + " to RGB");
    }
    // Source: the stream's matrix and range. Destination: full-range RGB. Ignored (harmlessly)
    // for RGB sources.
    sws_setColorspaceDetails(sws_.get(),
                             sws_getCoefficients(cs),
                             full_range,
                             sws_getCoefficients(SWS_CS_DEFAULT),
                             1,
                             0,
                             1 << 16,
                             1 << 16);
    std::copy(key, key + 5, sws_key_);
  }
  cv::Mat rgb16(stored_height_, stored_width_, CV_16UC3);
  uint8_t* dst[4] = {rgb16.data, nullptr, nullptr, nullptr};
  int dst_stride[4] = {static_cast<int>(rgb16.step[0]), 0, 0, 0};
  sws_scale(sws_.get(), decoded.data, decoded.linesize, 0, decoded.height, dst, dst_stride);
  cv::Mat rgb_stored;
  rgb16.convertTo(rgb_stored, CV_32FC3, 1.0 / 65535.0);
  switch (info_.rotation_deg) {
    case 90:
      cv::rotate(rgb_stored, *rgb, cv::ROTATE_90_CLOCKWISE);
      break;
    case 180:
      cv::rotate(rgb_stored, *rgb, cv::ROTATE_180);
      break;
    case 270:
      cv::rotate(rgb_stored, *rgb, cv::ROTATE_90_COUNTERCLOCKWISE);
      break;
    default:
      *rgb = rgb_stored;
  }
  return Status::Ok();
}

StatusOr<bool> VideoFrameSource::Next(Frame* frame) {
  if (!error_.ok()) return error_;
  if (ended_) return false;
  while (true) {
    int err = avcodec_receive_frame(decoder_.get(), decoded_.get());
    if (err == 0) {
      int64_t pts = decoded_->best_effort_timestamp;
      if (pts == AV_NOPTS_VALUE) {
        pts = last_pts_ == AV_NOPTS_VALUE ? start_pts_ : last_pts_ + frame_duration_;
      }
      last_pts_ = pts;
      frame->index = next_index_++;
      frame->pts = pts;
      frame->time_s = static_cast<double>(pts - start_pts_) * av_q2d(stream_->time_base);
      const Status converted = Convert(*decoded_, &frame->rgb);
      av_frame_unref(decoded_.get());
      if (!converted.ok()) return Fail(converted);
      return true;
    }
    if (err == AVERROR_EOF) {
      ended_ = true;
      if (!pending_error_.ok()) return Fail(pending_error_);
      return false;
    }
    if (err != AVERROR(EAGAIN)) {
      return Fail(CorruptData(path_ + ": cannot decode frame " + std::to_string(next_index_) +
                              " (" + libav::ErrorString(err) + ")"));
    }
    if (draining_) {  // EAGAIN while draining would be a decoder bug; end rather than spin.
      ended_ = true;
      if (!pending_error_.ok()) return Fail(pending_error_);
      return false;
    }
    err = av_read_frame(format_.get(), packet_.get());
    if (err < 0) {
      if (err != AVERROR_EOF) {
        pending_error_ =
            CorruptData(path_ + ": truncated or corrupt after frame " +
                        std::to_string(next_index_) + " (" + libav::ErrorString(err) + ")");
      }
      avcodec_send_packet(decoder_.get(), nullptr);  // Flush: drain the delayed frames.
      draining_ = true;
      continue;
    }
    if (packet_->stream_index != stream_index_) {
      av_packet_unref(packet_.get());
      continue;
    }
    if (packet_->flags & AV_PKT_FLAG_CORRUPT) {
      av_packet_unref(packet_.get());
      pending_error_ = CorruptData(path_ + ": truncated or corrupt after frame " +
                                   std::to_string(next_index_) + " (incomplete packet)");
      avcodec_send_packet(decoder_.get(), nullptr);
      draining_ = true;
      continue;
    }
    err = avcodec_send_packet(decoder_.get(), packet_.get());
    av_packet_unref(packet_.get());
    if (err < 0 && err != AVERROR(EAGAIN) && err != AVERROR_INVALIDDATA) {
      return Fail(CorruptData(path_ + ": cannot decode after frame " + std::to_string(next_index_) +
                              " (" + libav::ErrorString(err) + ")"));
    }
    if (err == AVERROR_INVALIDDATA) {
      pending_error_ =
          CorruptData(path_ + ": corrupt video data after frame " + std::to_string(next_index_));
    }
  }
}

}  // namespace

StatusOr<std::unique_ptr<FrameSource>> OpenVideoFrameSource(const std::string& path) {
  auto source = std::make_unique<VideoFrameSource>(path);
  NRT_RETURN_IF_ERROR(source->Init());
  return std::unique_ptr<FrameSource>(std::move(source));
}

}  // namespace nrt::internal
