// Shared helpers for the editing tests: a temporary directory, ffmpeg-made clips, synthetic
// frames with a frame-number barcode, PSNR.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <opencv2/core.hpp>
#include <string>

namespace nrt::testing {

// A fresh directory removed with everything in it when the object goes away.
class TempDir {
 public:
  TempDir() {
    static int counter = 0;
    path_ = std::filesystem::temp_directory_path() /
            ("nrt_editing_test_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  std::string File(const std::string& name) const { return (path_ / name).string(); }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

// Runs the ffmpeg CLI quietly; true on success.
inline bool Ffmpeg(const std::string& args) {
  const std::string command = "ffmpeg -nostdin -v error -y " + args + " > /dev/null 2>&1";
  return std::system(command.c_str()) == 0;
}

// Runs a shell command and returns its stdout, trimmed.
inline std::string Capture(const std::string& command) {
  std::string out;
  FILE* pipe = ::popen(command.c_str(), "r");
  if (pipe == nullptr) return out;
  char buf[256];
  while (std::fgets(buf, sizeof(buf), pipe) != nullptr) out += buf;
  ::pclose(pipe);
  while (!out.empty() && (out.back() == '\n' || out.back() == ' ')) out.pop_back();
  return out;
}

constexpr int kBarcodeBits = 8;
constexpr int kBarcodeBlock = 16;  // Pixels per bit block: survives 4:2:0 and CRF coding.

// A smooth colour gradient with hard-edged squares (so coding error shows), plus a row of
// kBarcodeBits black/white blocks along the top encoding `frame_number`.
inline cv::Mat SyntheticFrame(int width, int height, int frame_number) {
  cv::Mat rgb(height, width, CV_32FC3);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const float u = static_cast<float>(x) / width;
      const float v = static_cast<float>(y) / height;
      const bool square = ((x / 24) + (y / 24)) % 2 == 0;
      cv::Vec3f c(0.2f + 0.6f * u, 0.25f + 0.5f * v, 0.5f + 0.3f * std::sin(6.0f * (u + v)));
      if (square) c *= 0.55f;
      rgb.at<cv::Vec3f>(y, x) = c;
    }
  }
  for (int bit = 0; bit < kBarcodeBits; ++bit) {
    const float value = (frame_number >> bit) & 1 ? 1.0f : 0.0f;
    rgb(cv::Rect(bit * kBarcodeBlock, 0, kBarcodeBlock, kBarcodeBlock))
        .setTo(cv::Scalar(value, value, value));
  }
  return rgb;
}

// Reads the barcode back: each block's centre mean above one half is a set bit.
inline int ReadBarcode(const cv::Mat& rgb) {
  int number = 0;
  for (int bit = 0; bit < kBarcodeBits; ++bit) {
    const cv::Rect centre(bit * kBarcodeBlock + 4, 4, kBarcodeBlock - 8, kBarcodeBlock - 8);
    const cv::Scalar mean = cv::mean(rgb(centre));
    if ((mean[0] + mean[1] + mean[2]) / 3.0 > 0.5) number |= 1 << bit;
  }
  return number;
}

// PSNR in dB of `b` against `a`, peak 1.
inline double Psnr(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat diff;
  cv::absdiff(a, b, diff);
  diff = diff.mul(diff);
  const cv::Scalar s = cv::mean(diff);
  const double mse = (s[0] + s[1] + s[2]) / 3.0;
  return mse <= 0 ? 200.0 : 10.0 * std::log10(1.0 / mse);
}

}  // namespace nrt::testing
