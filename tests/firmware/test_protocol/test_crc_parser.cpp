// CRC-32 and the byte-at-a-time line parser.
#include <doctest.h>

#include <cstring>
#include <random>
#include <string>

#include "../support/ref_crc32.h"
#include "crc32.h"
#include "protocol_parser.h"

using dfr::LineParser;

TEST_CASE("crc32 matches the IEEE/zlib check values") {
    CHECK(dfr::crc32("123456789", 9) == 0xCBF43926u);
    CHECK(dfr::crc32("", 0) == 0u);
    CHECK(dfr::crc32("a", 1) == 0xE8B7BE43u);
    const char* fox = "The quick brown fox jumps over the lazy dog";
    CHECK(dfr::crc32(fox, std::strlen(fox)) == 0x414FA339u);
}

TEST_CASE("crc32 continued over pieces equals crc32 of the whole") {
    std::mt19937 rng(7);
    std::string data(1000, '\0');
    for (auto& c : data) c = static_cast<char>(rng());
    const uint32_t whole = dfr::crc32(data.data(), data.size());
    for (size_t cut : {size_t(0), size_t(1), size_t(63), size_t(500), size_t(999), size_t(1000)}) {
        uint32_t c = dfr::crc32Update(0, data.data(), cut);
        c = dfr::crc32Update(c, data.data() + cut, data.size() - cut);
        CHECK(c == whole);
    }
}

TEST_CASE("crc32 (slice-by-4) equals the bit-at-a-time definition at every length and alignment") {
    // lengths 0..300 from each of the four alignments, and continued over a
    // cut anywhere: the four-byte steps and the byte tail must agree with
    // the definition (support/ref_crc32.h), not only with each other
    std::mt19937 rng(11);
    std::string data(310, '\0');
    for (auto& c : data) c = static_cast<char>(rng());
    int checked = 0;
    for (size_t align = 0; align < 4; ++align) {
        for (size_t n = 0; n <= 300; ++n) {
            const std::string piece = data.substr(align, n);
            const uint32_t want = refCrc32(piece);
            CHECK(dfr::crc32(data.data() + align, n) == want);
            const size_t cut = n / 3;
            const uint32_t c = dfr::crc32Update(dfr::crc32(data.data() + align, cut),
                                                data.data() + align + cut, n - cut);
            CHECK(c == want);
            ++checked;
        }
    }
    // every byte value alone
    for (int b = 0; b < 256; ++b) {
        const char c = static_cast<char>(b);
        CHECK(dfr::crc32(&c, 1) == refCrc32(std::string(1, c)));
    }
    MESSAGE("crc32 lengths x alignments checked: " << checked);
}

namespace {

// Feed a string, return the results of every byte that was not None.
std::string feedAll(LineParser& p, const std::string& s, std::string* last_line = nullptr) {
    std::string results;
    for (unsigned char b : s) {
        const LineParser::Result r = p.feed(b);
        if (r == LineParser::Result::Line) {
            results += 'L';
            if (last_line) *last_line = std::string(p.line(), p.length());
        } else if (r == LineParser::Result::Garbage) {
            results += 'G';
        } else if (r == LineParser::Result::TooLong) {
            results += 'T';
        }
    }
    return results;
}

}  // namespace

TEST_CASE("parser: a partial line gives nothing until its end arrives") {
    LineParser p;
    std::string line;
    CHECK(feedAll(p, "sta", &line) == "");
    CHECK(feedAll(p, "tu", &line) == "");
    CHECK(feedAll(p, "s\n", &line) == "L");
    CHECK(line == "status");
}

TEST_CASE("parser: LF, CR and CRLF each end exactly one line; empty lines are ignored") {
    LineParser p;
    std::string line;
    CHECK(feedAll(p, "a\nb\rc\r\nd\n\n\r\n\r\r", &line) == "LLLL");
    CHECK(line == "d");
}

TEST_CASE("parser: backspace, DEL, Ctrl-C and TAB edit the line as a terminal would") {
    LineParser p;
    std::string line;
    CHECK(feedAll(p, "statx\bus\n", &line) == "L");
    CHECK(line == "status");
    CHECK(feedAll(p, "lisx\x7ft\n", &line) == "L");
    CHECK(line == "list");
    CHECK(feedAll(p, "garbage typed\x03list\n", &line) == "L");
    CHECK(line == "list");
    CHECK(feedAll(p, "get\tA.TXT\n", &line) == "L");
    CHECK(line == "get A.TXT");
    CHECK(feedAll(p, "\b\b\bid\n", &line) == "L");  // backspace on empty line: harmless
    CHECK(line == "id");
}

TEST_CASE("parser: the longest accepted line and one byte more") {
    LineParser p;
    std::string line;
    const std::string max(LineParser::kMaxLine, 'x');
    CHECK(feedAll(p, max + "\n", &line) == "L");
    CHECK(line == max);
    CHECK(feedAll(p, max + "y\n") == "T");
    CHECK(p.droppedLength() == LineParser::kMaxLine + 1);
    // A very long line is one error, and the next line is clean again.
    CHECK(feedAll(p, std::string(100000, 'z') + "\nid\n", &line) == "TL");
    CHECK(line == "id");
}

TEST_CASE("parser: a non-printable byte makes the whole line garbage, once") {
    LineParser p;
    std::string line;
    CHECK(feedAll(p, std::string("sta\x01tu\xffs\n")) == "G");
    CHECK(p.badByte() == 0x01);
    CHECK(p.badColumn() == 4);
    CHECK(feedAll(p, std::string("\x00\x00\x00\n", 4)) == "G");
    CHECK(p.badByte() == 0x00);
    CHECK(feedAll(p, "status\n", &line) == "L");
    CHECK(line == "status");
}

TEST_CASE("parser: a million random bytes never overrun and only printable lines come out") {
    LineParser p;
    std::mt19937 rng(12345);
    size_t lines = 0, garbage = 0, too_long = 0;
    for (int i = 0; i < 1000000; ++i) {
        // Mostly printable with some line ends and control bytes, so that all
        // three outcomes occur often.
        const uint32_t r = rng();
        uint8_t b;
        switch (r % 8) {
            case 0: b = static_cast<uint8_t>(r >> 8); break;  // any byte
            case 1: b = (r >> 8) % 40 == 0 ? '\n' : 'a'; break;
            default: b = static_cast<uint8_t>(0x20 + (r >> 8) % 95); break;
        }
        const LineParser::Result res = p.feed(b);
        REQUIRE(p.length() <= LineParser::kMaxLine);
        if (res == LineParser::Result::Line) {
            ++lines;
            REQUIRE(std::strlen(p.line()) == p.length());
            for (size_t k = 0; k < p.length(); ++k) {
                const unsigned char c = static_cast<unsigned char>(p.line()[k]);
                REQUIRE(c >= 0x20);
                REQUIRE(c <= 0x7E);
            }
        } else if (res == LineParser::Result::Garbage) {
            ++garbage;
            REQUIRE(p.badColumn() >= 1);
        } else if (res == LineParser::Result::TooLong) {
            ++too_long;
            REQUIRE(p.droppedLength() > LineParser::kMaxLine);
        }
    }
    CHECK(lines > 100);
    CHECK(garbage > 100);
    CHECK(too_long > 10);
}

namespace {

// Feeds one line (with '\n'), then takes its checksum suffix.
struct Taken {
    std::string fed;  // "L" if a line came out
    LineParser::Checksum kind = LineParser::Checksum::None;
    std::string line;
    unsigned said = 999, actual = 999;
};

Taken take(LineParser& p, const std::string& s) {
    Taken t;
    std::string line;
    t.fed = feedAll(p, s, &line);
    if (t.fed != "L") return t;
    uint8_t said = 0xEE, actual = 0xEE;
    t.kind = p.takeChecksum(said, actual);
    if (t.kind != LineParser::Checksum::None) {
        t.said = said;
        t.actual = actual;
    }
    t.line = std::string(p.line(), p.length());
    REQUIRE(std::strlen(p.line()) == p.length());
    return t;
}

}  // namespace

TEST_CASE("parser checksum: *HH is the XOR of the bytes before '*', either case, cut off") {
    using C = LineParser::Checksum;
    LineParser p;
    // 'i' ^ 'd' = 0x69 ^ 0x64 = 0x0D.
    Taken t = take(p, "id*0D\n");
    CHECK(t.kind == C::Good);
    CHECK(t.line == "id");
    CHECK(t.said == 0x0D);
    t = take(p, "id*0d\n");
    CHECK(t.kind == C::Good);
    CHECK(t.line == "id");
    t = take(p, "id*0E\n");
    CHECK(t.kind == C::Bad);
    CHECK(t.said == 0x0E);
    CHECK(t.actual == 0x0D);
    CHECK(t.line == "id");
    // 'a' ^ 'b' = 0x03; "ab*03"; an upper/lower mix in the digits.
    t = take(p, "AbC*4a\n");  // 0x41 ^ 0x62 ^ 0x43 = 0x60
    CHECK(t.kind == C::Bad);
    CHECK(t.actual == 0x60);
    t = take(p, "AbC*60\n");
    CHECK(t.kind == C::Good);
    CHECK(t.line == "AbC");
    t = take(p, "xy*fF\n");  // 'x' ^ 'y' = 0x01: a wrong one with both digits hex
    CHECK(t.kind == C::Bad);
    CHECK(t.said == 0xFF);
    // A line that is only a suffix: the XOR of nothing is 0.
    t = take(p, "*00\n");
    CHECK(t.kind == C::Good);
    CHECK(t.line.empty());
    // A '*' inside the body is part of it; only the last three characters count.
    t = take(p, "a*b*4B\n");  // 'a' ^ '*' ^ 'b' = 0x61 ^ 0x2A ^ 0x62 = 0x29
    CHECK(t.kind == C::Bad);
    CHECK(t.actual == 0x29);
    CHECK(t.line == "a*b");
}

TEST_CASE("parser checksum: a '*' without exactly two hex digits at the very end is text") {
    using C = LineParser::Checksum;
    LineParser p;
    for (const char* s : {"help*1", "id*", "id*0", "id*0G", "id*G0", "id*0D ", "id*0D0", "id**0",
                          "id *1", "*1", "*", "0D", "id0D", "id+0D", "id*-1", "id* 0D"}) {
        CAPTURE(s);
        const Taken t = take(p, std::string(s) + "\n");
        REQUIRE(t.fed == "L");
        CHECK(t.kind == C::None);
        CHECK(t.line == s);
    }
}

TEST_CASE("parser checksum: it covers the edited line; the 96-character limit includes it") {
    using C = LineParser::Checksum;
    LineParser p;
    // Typed with mistakes and corrected: the checksum is over what remains.
    Taken t = take(p, "ix\bd*0E\b\x7f" "0D\n");
    CHECK(t.kind == C::Good);
    CHECK(t.line == "id");
    t = take(p, "rm X.TXT*00\x15id*0D\n");  // Ctrl-U dropped the first command
    CHECK(t.kind == C::Good);
    CHECK(t.line == "id");
    // 93 characters and the suffix: 96, accepted. 94 and the suffix: too long.
    std::string body(93, 'a');  // 93 'a's XOR to 'a' = 0x61
    t = take(p, body + "*61\n");
    CHECK(t.kind == C::Good);
    CHECK(t.line == body);
    body += 'a';                // 94 'a's XOR to 0
    CHECK(feedAll(p, body + "*00\n") == "T");
    CHECK(p.droppedLength() == 97);
    // Garbage stays garbage, whatever follows.
    CHECK(feedAll(p, std::string("i\x01" "d*0D\n")) == "G");
}
