// Tests for runtime/io/utf8.hpp and the config reader's refusal of text that is not UTF-8.
#include <gtest/gtest.h>

#include <string>

#include "runtime/io/config.hpp"
#include "runtime/io/utf8.hpp"

TEST(Utf8, AcceptsWellFormedAndFindsTheFirstBadByte) {
  EXPECT_TRUE(tamp::is_utf8(""));
  EXPECT_TRUE(tamp::is_utf8("plain ascii\n"));
  EXPECT_TRUE(tamp::is_utf8("\xC2\xB5 \xE2\x82\xAC \xF0\x9F\x98\x80 \xF4\x8F\xBF\xBF"));  // µ € emoji U+10FFFF
  EXPECT_EQ(tamp::invalid_utf8_at("ab\xFF"), 2u);
  EXPECT_EQ(tamp::invalid_utf8_at("a\xC0\xAF"), 1u);          // overlong '/'
  EXPECT_EQ(tamp::invalid_utf8_at("\xED\xA0\x80"), 0u);       // surrogate U+D800
  EXPECT_EQ(tamp::invalid_utf8_at("\xF4\x90\x80\x80"), 0u);   // above U+10FFFF
  EXPECT_EQ(tamp::invalid_utf8_at("ok\xE2\x82"), 2u);         // cut short
  EXPECT_EQ(tamp::invalid_utf8_at("\xE2\x28\xA1"), 0u);       // bad continuation
}

TEST(Utf8, ConfigRefusesInvalidTextWithItsLineAndInvalidSetValues) {
  try {
    tamp::parse_config("[sample]\npacking = 'a\xFF'\n", "bad.toml");
    ADD_FAILURE() << "accepted";
  } catch (const tamp::ConfigError& e) {
    EXPECT_EQ(std::string(e.what()), "bad.toml:2: not UTF-8 text (byte 22)");
  }
  try {
    tamp::parse_config("", "ok.toml", {"sample.packing=\x91" "dir/p.txt"});
    ADD_FAILURE() << "accepted";
  } catch (const tamp::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("must be UTF-8 text"), std::string::npos) << e.what();
  }
}
