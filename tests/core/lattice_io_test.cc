#include "core/lattice_io.h"

#include <gtest/gtest.h>

namespace nrt {
namespace {

LatticeSequence MakeSequence() {
  LatticeSequence seq;
  seq.width = 640;
  seq.height = 360;
  seq.fps = 29.97;
  seq.coupling = Coupling::kLoose;
  for (int f = 0; f < 3; ++f) {
    Lattice lattice;
    lattice.frame_index = f;
    for (int i = -1; i < 2; ++i) {
      Texton t;
      t.i = i;
      t.j = f;
      t.quad = {cv::Point2d(10.12345678 + i, 20), cv::Point2d(30, 20.5), cv::Point2d(10, 40),
                cv::Point2d(30.25, 40)};
      t.visibility = 0.25 * (i + 2);
      lattice.textons.push_back(t);
    }
    seq.frames.push_back(lattice);
  }
  return seq;
}

TEST(LatticeIo, RoundTripsAllFieldsTo1e4Px) {
  const LatticeSequence seq = MakeSequence();
  auto parsed = ParseLatticeJson(FormatLatticeJson(seq), "mem.json");
  ASSERT_TRUE(parsed.ok()) << parsed.status().message();
  EXPECT_EQ(parsed->width, 640);
  EXPECT_EQ(parsed->height, 360);
  EXPECT_DOUBLE_EQ(parsed->fps, 29.97);
  EXPECT_EQ(parsed->coupling, Coupling::kLoose);
  ASSERT_EQ(parsed->frames.size(), 3u);
  for (size_t f = 0; f < 3; ++f) {
    ASSERT_EQ(parsed->frames[f].textons.size(), 3u);
    for (size_t k = 0; k < 3; ++k) {
      const Texton& a = seq.frames[f].textons[k];
      const Texton& b = parsed->frames[f].textons[k];
      EXPECT_EQ(a.i, b.i);
      EXPECT_EQ(a.j, b.j);
      EXPECT_NEAR(a.visibility, b.visibility, 1e-9);
      for (int c = 0; c < 4; ++c) {
        EXPECT_NEAR(a.quad[c].x, b.quad[c].x, 0.5e-4);
        EXPECT_NEAR(a.quad[c].y, b.quad[c].y, 0.5e-4);
      }
    }
  }
}

TEST(LatticeIo, KeepsDocumentedKeyOrder) {
  const std::string text = FormatLatticeJson(MakeSequence());
  EXPECT_EQ(text.rfind("{\"format\":\"nrt-lattice\",\"version\":1,", 0), 0u) << text.substr(0, 80);
}

TEST(LatticeIo, IgnoresUnknownFields) {
  const std::string text = R"({"format":"nrt-lattice","version":1,"width":4,"height":3,"fps":0,
    "coupling":"tight","tool":"x","frames":[{"index":0,"residual":2,"textons":[
    {"i":0,"j":0,"quad":[[0,0],[1,0],[0,1],[1,1]],"visibility":1,"score":0.3}]}]})";
  auto parsed = ParseLatticeJson(text, "x.json");
  ASSERT_TRUE(parsed.ok()) << parsed.status().message();
  EXPECT_EQ(parsed->frames[0].textons.size(), 1u);
}

struct BadCase {
  const char* json;
  const char* expected_fragment;
};

class LatticeIoErrors : public ::testing::TestWithParam<BadCase> {};

TEST_P(LatticeIoErrors, NameTheFileAndJsonPath) {
  auto parsed = ParseLatticeJson(GetParam().json, "bad.json");
  ASSERT_FALSE(parsed.ok());
  EXPECT_EQ(parsed.status().code(), StatusCode::kCorruptData);
  const std::string& m = parsed.status().message();
  EXPECT_EQ(m.rfind("bad.json: ", 0), 0u) << m;
  EXPECT_NE(m.find(GetParam().expected_fragment), std::string::npos) << m;
  EXPECT_EQ(m.find('\n'), std::string::npos) << "one line: " << m;
}

constexpr char kHead[] =
    R"({"format":"nrt-lattice","version":1,"width":4,"height":3,"fps":30,"coupling":"tight",)";

INSTANTIATE_TEST_SUITE_P(
    Cases,
    LatticeIoErrors,
    ::testing::Values(
        BadCase{"{\"format\": ", "not valid JSON"},
        BadCase{"[1,2]", "top level"},
        BadCase{R"({"format":"other","version":1})", "format"},
        BadCase{R"({"format":"nrt-lattice","version":2})", "version 2 is not supported"},
        BadCase{R"({"format":"nrt-lattice","version":1,"width":4,"height":3,"fps":30,
                 "coupling":"sticky","frames":[]})",
                "coupling"},
        BadCase{R"({"format":"nrt-lattice","version":1,"width":4,"height":3,"fps":30,
                 "coupling":"tight"})",
                "missing \"frames\""},
        BadCase{R"({"format":"nrt-lattice","version":1,"width":4,"height":3,"fps":30,
                 "coupling":"tight","frames":[{"index":0,"textons":[{"i":0,"j":0,
                 "quad":[[0,0],[1,0],[0,1]],"visibility":1}]}]})",
                "frames[0].textons[0].quad: expected an array of 4 points"},
        BadCase{R"({"format":"nrt-lattice","version":1,"width":4,"height":3,"fps":30,
                 "coupling":"tight","frames":[{"index":0,"textons":[]},{"index":1,"textons":[
                 {"i":0,"j":0,"quad":[[0,0],[1,0],[0,1],[1,"y"]],"visibility":1}]}]})",
                "frames[1].textons[0].quad[3]: expected [x, y] numbers"},
        BadCase{R"({"format":"nrt-lattice","version":1,"width":4,"height":3,"fps":30,
                 "coupling":"tight","frames":[{"index":0,"textons":[{"i":0.5,"j":0,
                 "quad":[[0,0],[1,0],[0,1],[1,1]],"visibility":1}]}]})",
                "frames[0].textons[0].i: expected an integer"},
        BadCase{R"({"format":"nrt-lattice","version":1,"width":4,"height":3,"fps":30,
                 "coupling":"tight","frames":[{"index":0,"textons":[{"i":0,"j":0,
                 "quad":[[0,0],[1,0],[0,1],[1,1]],"visibility":1.5}]}]})",
                "visibility: must be in [0, 1]"}));

}  // namespace
}  // namespace nrt
