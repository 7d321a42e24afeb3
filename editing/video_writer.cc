// H.264 MP4 writer: RGB float -> yuv420p, or yuv444p for an odd width or height, 8 or 10 bits
// (BT.709, tv range), with swscale, libx264, optional stream copy of a source file's audio, written to a
// temporary name and renamed at Finish().
#include <algorithm>
#include <array>
#include <opencv2/core.hpp>
#include <string>
#include <utility>

#include "core/atomic_file.h"
#include "editing/libav_util.h"
#include "editing/media.h"

extern "C" {
#include <libavutil/opt.h>
}

namespace nrt {
namespace {

constexpr std::array<const char*, 10> kPresets = {"ultrafast",
                                                  "superfast",
                                                  "veryfast",
                                                  "faster",
                                                  "fast",
                                                  "medium",
                                                  "slow",
                                                  "slower",
                                                  "veryslow",
                                                  "placebo"};

class LibavVideoWriter final : public VideoWriter {
 public:
  LibavVideoWriter(std::string path, int width, int height, VideoWriterOptions options)
      : pending_(path),
        path_(std::move(path)),
        width_(width),
        height_(height),
        options_(std::move(options)) {}

  Status Init();
  Status Write(const cv::Mat& rgb) override;
  Status WriteAt(const cv::Mat& rgb, int64_t pts) override;
  Status Finish() override;

 private:
  Status OpenAudio();
  Status Fail(Status status) {
    error_ = std::move(status);
    return error_;
  }
  // Sends `frame` (nullptr flushes) and writes every packet the encoder has ready.
  Status Encode(const AVFrame* frame);
  // Copies source audio packets that start before `until_s` seconds.
  Status CopyAudioUntil(double until_s);
  bool timed() const { return options_.time_base.num > 0 && options_.time_base.den > 0; }
  // Converts and encodes one frame at `pts` (encoder time base), then copies the audio that
  // starts before the frame ends.
  Status EncodeFrame(const cv::Mat& rgb, int64_t pts);

  // Declared first so that it is destroyed last, after the output file is closed.
  PendingFile pending_;
  std::string path_;
  int width_;
  int height_;
  // 4:2:0 halves the chroma planes, which needs an even size; 4:4:4 keeps any size exactly.
  AVPixelFormat yuv_format_ = AV_PIX_FMT_YUV420P;
  VideoWriterOptions options_;

  libav::OutputContextPtr output_;
  libav::CodecContextPtr encoder_;
  libav::SwsPtr sws_;
  libav::FramePtr yuv_;
  libav::PacketPtr packet_;
  AVStream* video_stream_ = nullptr;

  libav::InputContextPtr audio_input_;
  int audio_in_index_ = -1;
  AVStream* audio_stream_ = nullptr;
  libav::PacketPtr audio_packet_;
  bool audio_done_ = true;
  bool audio_held_ = false;  // audio_packet_ holds a packet read but not yet written.
  double audio_held_start_s_ = 0.0;

  int64_t frames_written_ = 0;
  int64_t last_pts_ = 0;
  double video_end_s_ = 0.0;  // Where the frames written so far end, in source seconds.
  bool finished_ = false;
  Status error_;
};

Status LibavVideoWriter::OpenAudio() {
  NRT_ASSIGN_OR_RETURN(audio_input_, libav::OpenInput(options_.audio_source));
  audio_in_index_ = av_find_best_stream(audio_input_.get(), AVMEDIA_TYPE_AUDIO, -1, -1, nullptr, 0);
  if (audio_in_index_ < 0) {
    audio_input_.reset();  // No audio to copy: not an error.
    return Status::Ok();
  }
  const AVStream* in = audio_input_->streams[audio_in_index_];
  if (avformat_query_codec(output_->oformat, in->codecpar->codec_id, FF_COMPLIANCE_NORMAL) != 1) {
    return Unsupported(options_.audio_source + ": its audio codec " +
                       avcodec_get_name(in->codecpar->codec_id) + " cannot be copied into " +
                       path_);
  }
  audio_stream_ = avformat_new_stream(output_.get(), nullptr);
  if (audio_stream_ == nullptr) return Internal(path_ + ": cannot add an audio stream");
  int err = avcodec_parameters_copy(audio_stream_->codecpar, in->codecpar);
  if (err < 0) return Internal(path_ + ": " + libav::ErrorString(err));
  audio_stream_->codecpar->codec_tag = 0;
  audio_stream_->time_base = in->time_base;
  audio_packet_.reset(av_packet_alloc());
  if (!audio_packet_) return Internal(path_ + ": out of memory");
  audio_done_ = false;
  return Status::Ok();
}

Status LibavVideoWriter::Init() {
  libav::InitLogging();
  NRT_RETURN_IF_ERROR(options_.Validate());
  if (width_ <= 0 || height_ <= 0) {
    return InvalidArgument(path_ + ": frame size " + std::to_string(width_) + "x" +
                           std::to_string(height_) + " must be positive");
  }
  const bool subsampled = width_ % 2 == 0 && height_ % 2 == 0;
  if (options_.bit_depth == 10) {
    yuv_format_ = subsampled ? AV_PIX_FMT_YUV420P10LE : AV_PIX_FMT_YUV444P10LE;
  } else {
    yuv_format_ = subsampled ? AV_PIX_FMT_YUV420P : AV_PIX_FMT_YUV444P;
  }
  NRT_RETURN_IF_ERROR(CheckWritableOutput(path_));
  const std::string& temp = pending_.temp_path();

  AVFormatContext* raw = nullptr;
  int err = avformat_alloc_output_context2(&raw, nullptr, nullptr, temp.c_str());
  if (err < 0 || raw == nullptr) {
    err = avformat_alloc_output_context2(&raw, nullptr, "mp4", temp.c_str());
  }
  if (err < 0 || raw == nullptr) {
    return Internal(path_ + ": cannot create the output (" + libav::ErrorString(err) + ")");
  }
  output_.reset(raw);

  const AVCodec* codec = avcodec_find_encoder_by_name("libx264");
  if (codec == nullptr) return Unsupported(path_ + ": libavcodec was built without libx264");
  encoder_.reset(avcodec_alloc_context3(codec));
  if (!encoder_) return Internal(path_ + ": out of memory");
  const AVRational rate{options_.frame_rate.num, options_.frame_rate.den};
  encoder_->width = width_;
  encoder_->height = height_;
  encoder_->pix_fmt = yuv_format_;
  encoder_->time_base = timed() ? AVRational{options_.time_base.num, options_.time_base.den} : av_inv_q(rate);
  encoder_->framerate = rate;
  encoder_->sample_aspect_ratio = AVRational{options_.sample_aspect_ratio.num, options_.sample_aspect_ratio.den};
  encoder_->color_range = AVCOL_RANGE_MPEG;
  encoder_->color_primaries = AVCOL_PRI_BT709;
  encoder_->color_trc = AVCOL_TRC_BT709;
  encoder_->colorspace = AVCOL_SPC_BT709;
  if (output_->oformat->flags & AVFMT_GLOBALHEADER) {
    encoder_->flags |= AV_CODEC_FLAG_GLOBAL_HEADER;
  }
  av_opt_set(encoder_->priv_data, "preset", options_.preset.c_str(), 0);
  av_opt_set(encoder_->priv_data, "crf", std::to_string(options_.crf).c_str(), 0);
  err = avcodec_open2(encoder_.get(), codec, nullptr);
  if (err < 0) {
    return Internal(path_ + ": cannot open the libx264 encoder (" + libav::ErrorString(err) + ")");
  }

  video_stream_ = avformat_new_stream(output_.get(), nullptr);
  if (video_stream_ == nullptr) return Internal(path_ + ": cannot add a video stream");
  err = avcodec_parameters_from_context(video_stream_->codecpar, encoder_.get());
  if (err < 0) return Internal(path_ + ": " + libav::ErrorString(err));
  video_stream_->time_base = encoder_->time_base;
  video_stream_->sample_aspect_ratio = encoder_->sample_aspect_ratio;
  // The MP4 muxer writes a timecode track from this tag.
  if (!options_.timecode.empty()) av_dict_set(&video_stream_->metadata, "timecode", options_.timecode.c_str(), 0);
  video_stream_->avg_frame_rate = rate;
  video_stream_->r_frame_rate = rate;

  if (!options_.audio_source.empty()) NRT_RETURN_IF_ERROR(OpenAudio());

  if (!(output_->oformat->flags & AVFMT_NOFILE)) {
    err = avio_open(&output_->pb, temp.c_str(), AVIO_FLAG_WRITE);
    if (err < 0) {
      return IoError(path_ + ": cannot open for writing (" + libav::ErrorString(err) + ")");
    }
  }
  AVDictionary* mux_options = nullptr;
  av_dict_set(&mux_options, "movflags", "+faststart", 0);
  err = avformat_write_header(output_.get(), &mux_options);
  av_dict_free(&mux_options);
  if (err < 0) {
    return IoError(path_ + ": cannot write the header (" + libav::ErrorString(err) + ")");
  }

  sws_.reset(sws_getContext(width_,
                            height_,
                            AV_PIX_FMT_RGB48,
                            width_,
                            height_,
                            yuv_format_,
                            SWS_BICUBIC | SWS_ACCURATE_RND | SWS_FULL_CHR_H_INT,
                            nullptr,
                            nullptr,
                            nullptr));
  if (!sws_) return Internal(path_ + ": cannot create the RGB to Y'CbCr converter");
  // Source: full-range RGB. Destination: BT.709 matrix, tv range, matching the tags.
  sws_setColorspaceDetails(sws_.get(),
                           sws_getCoefficients(SWS_CS_ITU709),
                           1,
                           sws_getCoefficients(SWS_CS_ITU709),
                           0,
                           0,
                           1 << 16,
                           1 << 16);
  yuv_.reset(av_frame_alloc());
  packet_.reset(av_packet_alloc());
  if (!yuv_ || !packet_) return Internal(path_ + ": out of memory");
  yuv_->format = yuv_format_;
  yuv_->width = width_;
  yuv_->height = height_;
  yuv_->color_range = AVCOL_RANGE_MPEG;
  yuv_->colorspace = AVCOL_SPC_BT709;
  yuv_->color_primaries = AVCOL_PRI_BT709;
  yuv_->color_trc = AVCOL_TRC_BT709;
  err = av_frame_get_buffer(yuv_.get(), 0);
  if (err < 0) return Internal(path_ + ": " + libav::ErrorString(err));
  return Status::Ok();
}

Status LibavVideoWriter::Encode(const AVFrame* frame) {
  int err = avcodec_send_frame(encoder_.get(), frame);
  if (err < 0) return IoError(path_ + ": encoding failed (" + libav::ErrorString(err) + ")");
  while (true) {
    err = avcodec_receive_packet(encoder_.get(), packet_.get());
    if (err == AVERROR(EAGAIN) || err == AVERROR_EOF) return Status::Ok();
    if (err < 0) return IoError(path_ + ": encoding failed (" + libav::ErrorString(err) + ")");
    av_packet_rescale_ts(packet_.get(), encoder_->time_base, video_stream_->time_base);
    packet_->stream_index = video_stream_->index;
    err = av_interleaved_write_frame(output_.get(), packet_.get());
    if (err < 0) return IoError(path_ + ": write failed (" + libav::ErrorString(err) + ")");
  }
}

Status LibavVideoWriter::CopyAudioUntil(double until_s) {
  if (audio_done_) return Status::Ok();
  const AVStream* in = audio_input_->streams[audio_in_index_];
  while (true) {
    if (!audio_held_) {
      const int err = av_read_frame(audio_input_.get(), audio_packet_.get());
      if (err == AVERROR_EOF) {
        audio_done_ = true;
        return Status::Ok();
      }
      if (err < 0) {
        return CorruptData(options_.audio_source + ": cannot read audio (" +
                           libav::ErrorString(err) + ")");
      }
      if (audio_packet_->stream_index != audio_in_index_) {
        av_packet_unref(audio_packet_.get());
        continue;
      }
      const int64_t ts =
          audio_packet_->pts != AV_NOPTS_VALUE ? audio_packet_->pts : audio_packet_->dts;
      audio_held_start_s_ = ts == AV_NOPTS_VALUE ? 0.0 : ts * av_q2d(in->time_base);
      av_packet_rescale_ts(audio_packet_.get(), in->time_base, audio_stream_->time_base);
      audio_packet_->stream_index = audio_stream_->index;
      audio_packet_->pos = -1;
      audio_held_ = true;
    }
    if (audio_held_start_s_ >= until_s) {
      // Starts after the video so far: keep it for a later frame, or drop the rest at Finish.
      if (finished_) {
        av_packet_unref(audio_packet_.get());
        audio_held_ = false;
        audio_done_ = true;
      }
      return Status::Ok();
    }
    audio_held_ = false;
    const int err = av_interleaved_write_frame(output_.get(), audio_packet_.get());
    if (err < 0) {
      return IoError(path_ + ": writing audio failed (" + libav::ErrorString(err) + ")");
    }
  }
}

Status LibavVideoWriter::Write(const cv::Mat& rgb) {
  if (timed()) return Fail(Internal(path_ + ": Write on a writer with a time base (use WriteAt)"));
  return EncodeFrame(rgb, frames_written_);
}

Status LibavVideoWriter::WriteAt(const cv::Mat& rgb, int64_t pts) {
  if (!timed()) return Fail(Internal(path_ + ": WriteAt on a writer without a time base"));
  if (frames_written_ > 0 && pts <= last_pts_) {
    return Fail(InvalidArgument(path_ + ": frame " + std::to_string(frames_written_) + " at pts " +
                                std::to_string(pts) + " is not after the previous frame's (" +
                                std::to_string(last_pts_) + ")"));
  }
  return EncodeFrame(rgb, pts);
}

Status LibavVideoWriter::EncodeFrame(const cv::Mat& rgb, int64_t pts) {
  if (!error_.ok()) return error_;
  if (finished_) return Fail(Internal(path_ + ": Write after Finish"));
  if (rgb.type() != CV_32FC3 || rgb.cols != width_ || rgb.rows != height_) {
    return Fail(InvalidArgument(path_ + ": frame " + std::to_string(frames_written_) +
                                " must be CV_32FC3 " + std::to_string(width_) + "x" +
                                std::to_string(height_)));
  }
  cv::Mat rgb16;
  rgb.convertTo(rgb16, CV_16UC3, 65535.0);  // Saturates: clamps to [0, 1].
  int err = av_frame_make_writable(yuv_.get());
  if (err < 0) return Fail(Internal(path_ + ": " + libav::ErrorString(err)));
  const uint8_t* src[4] = {rgb16.data, nullptr, nullptr, nullptr};
  const int src_stride[4] = {static_cast<int>(rgb16.step[0]), 0, 0, 0};
  sws_scale(sws_.get(), src, src_stride, 0, height_, yuv_->data, yuv_->linesize);
  yuv_->pts = pts;
  Status status = Encode(yuv_.get());
  if (!status.ok()) return Fail(std::move(status));
  ++frames_written_;
  last_pts_ = pts;
  // The frame lasts one frame period: the audio up to its end goes with it.
  video_end_s_ = pts * av_q2d(encoder_->time_base) + 1.0 / options_.frame_rate.ToDouble();
  status = CopyAudioUntil(video_end_s_);
  if (!status.ok()) return Fail(std::move(status));
  return Status::Ok();
}

Status LibavVideoWriter::Finish() {
  if (!error_.ok()) return error_;
  if (finished_) return Fail(Internal(path_ + ": Finish called twice"));
  if (frames_written_ == 0) return Fail(InvalidArgument(path_ + ": no frames were written"));
  Status status = Encode(nullptr);
  if (!status.ok()) return Fail(std::move(status));
  finished_ = true;
  status = CopyAudioUntil(video_end_s_);
  if (!status.ok()) return Fail(std::move(status));
  int err = av_write_trailer(output_.get());
  if (err < 0) return Fail(IoError(path_ + ": cannot finish (" + libav::ErrorString(err) + ")"));
  err = avio_closep(&output_->pb);
  if (err < 0) return Fail(IoError(path_ + ": cannot close (" + libav::ErrorString(err) + ")"));
  status = pending_.Commit();
  if (!status.ok()) return Fail(std::move(status));
  return Status::Ok();
}

}  // namespace

Status VideoWriterOptions::Validate() const {
  if (frame_rate.num <= 0 || frame_rate.den <= 0) {
    return InvalidArgument("VideoWriterOptions.frame_rate = " + std::to_string(frame_rate.num) +
                           "/" + std::to_string(frame_rate.den) + ", must be > 0");
  }
  if (sample_aspect_ratio.num <= 0 || sample_aspect_ratio.den <= 0) {
    return InvalidArgument("VideoWriterOptions.sample_aspect_ratio = " + std::to_string(sample_aspect_ratio.num) +
                           ":" + std::to_string(sample_aspect_ratio.den) + ", must be > 0");
  }
  if (bit_depth != 8 && bit_depth != 10) {
    return InvalidArgument("VideoWriterOptions.bit_depth = " + std::to_string(bit_depth) + ", must be 8 or 10");
  }
  if (crf < 0 || crf > 51) {
    return InvalidArgument("VideoWriterOptions.crf = " + std::to_string(crf) +
                           ", must be in [0, 51]");
  }
  if (std::find(kPresets.begin(), kPresets.end(), preset) == kPresets.end()) {
    return InvalidArgument("VideoWriterOptions.preset = \"" + preset +
                           "\", must be one of ultrafast ... veryslow, placebo");
  }
  return Status::Ok();
}

VideoWriterOptions VideoWriterOptionsFor(const SourceInfo& source) {
  VideoWriterOptions options;
  options.frame_rate = source.frame_rate.num > 0 && source.frame_rate.den > 0 ? source.frame_rate : Rational{30, 1};
  if (source.time_base.num > 0 && source.time_base.den > 0) options.time_base = source.time_base;
  options.sample_aspect_ratio = source.sample_aspect_ratio;
  options.timecode = source.timecode;
  return options;
}

StatusOr<std::unique_ptr<VideoWriter>> VideoWriter::Open(const std::string& path,
                                                         int width,
                                                         int height,
                                                         const VideoWriterOptions& options) {
  auto writer = std::make_unique<LibavVideoWriter>(path, width, height, options);
  NRT_RETURN_IF_ERROR(writer->Init());
  return std::unique_ptr<VideoWriter>(std::move(writer));
}

}  // namespace nrt
