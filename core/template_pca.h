// The PCA representation of a lattice's texton templates (Lin & Liu 2007, Sec. 6.5.2): the
// templates' mean and the fewest principal components that keep a given fraction of their
// variance, each template replaced by its projection onto them.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

namespace nrt {

struct PcaTemplates {
  std::vector<cv::Mat> templates;  // Each input template, reconstructed from the components.
  int num_bases = 0;               // Components kept.
};

// `templates`: all the same size, CV_32FC1. `energy` in (0, 1]: the fraction of the variance
// (sum of eigenvalues) the kept components must reach; 0.95 in the paper. Fewer than two
// templates, or templates that are all equal, keep their mean only (0 bases).
PcaTemplates ProjectTemplates(const std::vector<cv::Mat>& templates, double energy);

}  // namespace nrt
