#include "core/template_pca.h"

#include <opencv2/core.hpp>

#include "core/check.h"

namespace nrt {

PcaTemplates ProjectTemplates(const std::vector<cv::Mat>& templates, double energy) {
  PcaTemplates out;
  if (templates.empty()) return out;
  const cv::Size size = templates[0].size();
  const int n = static_cast<int>(templates.size());
  cv::Mat data(n, size.area(), CV_32FC1);
  for (int k = 0; k < n; ++k) {
    NRT_CHECK(templates[k].size() == size && templates[k].type() == CV_32FC1);
    templates[k].clone().reshape(1, 1).copyTo(data.row(k));
  }
  cv::Mat mean;
  cv::reduce(data, mean, 0, cv::REDUCE_AVG);
  cv::Mat reconstructed;
  cv::Mat centred = data - cv::repeat(mean, n, 1);
  // Templates equal to float rounding have nothing to decompose.
  if (n >= 2 && cv::norm(centred, cv::NORM_INF) > 1e-6) {
    // OpenCV keeps the fewest components whose eigenvalues reach `energy` of their sum; with
    // fewer templates than pixels it works on the n x n covariance.
    const cv::PCA pca(data, mean, cv::PCA::DATA_AS_ROW, energy);
    out.num_bases = pca.eigenvectors.rows;
    reconstructed = pca.backProject(pca.project(data));
  } else {
    reconstructed = cv::repeat(mean, n, 1);
  }
  out.templates.resize(n);
  for (int k = 0; k < n; ++k) out.templates[k] = reconstructed.row(k).clone().reshape(1, size.height);
  return out;
}

}  // namespace nrt
