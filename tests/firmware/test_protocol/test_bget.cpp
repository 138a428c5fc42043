// `bget`: the binary chunk mode (docs/serial-protocol.md, "bget"). Frames are
// decoded here by a reference decoder written from the spec (not the
// recorder's code): sync, stuffing, header, CRC-32 of header and payload.
#include <doctest.h>

#include "../support/ref_crc32.h"

#include <random>
#include <string>
#include <vector>

#include "fake_target.h"
#include "protocol.h"

namespace {

struct BinRig {
    FakeTarget target;
    FakePort port;
    dfr::Protocol proto{target, port};

    // Send text and poll until everything is read and answered; the raw output.
    std::string run(const std::string& text, int max_polls = 1000000) {
        port.send(text);
        for (int i = 0; i < max_polls; ++i) {
            proto.poll();
            if (port.inputDone() && proto.idle()) break;
        }
        std::string out = port.out;
        port.out.clear();
        return out;
    }
};

std::vector<std::string> splitLines(const std::string& raw) {
    std::vector<std::string> lines;
    size_t start = 0;
    for (size_t nl = raw.find('\n'); nl != std::string::npos; nl = raw.find('\n', start)) {
        lines.push_back(raw.substr(start, nl - start));
        start = nl + 1;
    }
    return lines;
}

bool starts(const std::string& s, const std::string& p) { return s.rfind(p, 0) == 0; }

uint32_t le32(const std::string& b, size_t at) {
    uint32_t v = 0;
    for (int k = 3; k >= 0; --k) v = (v << 8) | static_cast<uint8_t>(b[at + size_t(k)]);
    return v;
}

// One frame line (without its '\n'): true and its offset and payload if it
// is a whole, undamaged frame. flip: the XOR of frames asked for with FRAME
// (undone after the stuffing is removed).
bool decodeFrame(const std::string& line, uint32_t& offset, std::string& payload,
                 uint8_t flip = 0) {
    if (line.empty() || static_cast<uint8_t>(line[0]) != 0x02) return false;
    std::string body;
    for (size_t k = 1; k < line.size(); ++k) {
        const uint8_t c = static_cast<uint8_t>(line[k]);
        if (c == '\r' || c == 0x03 || c == 0x15 || c == 0x18) return false;  // never raw
        if (c == 0x1B) {
            if (++k == line.size()) return false;
            body += static_cast<char>(static_cast<uint8_t>(line[k]) ^ 0x40);
        } else {
            body += static_cast<char>(c);
        }
    }
    for (auto& c : body) c = static_cast<char>(static_cast<uint8_t>(c) ^ flip);
    if (body.size() < 10) return false;
    const uint32_t n = static_cast<uint8_t>(body[4]) | (uint32_t(static_cast<uint8_t>(body[5])) << 8);
    if (body.size() != 6 + n + 4) return false;
    if (refCrc32(body.substr(0, 6 + n)) != le32(body, 6 + n)) return false;
    offset = le32(body, 0);
    payload = body.substr(6, n);
    return true;
}

struct BinResult {
    bool ok = false;          // begin, contiguous good frames, ok get with the right crc
    std::string data;
    int frames = 0, bad = 0;  // good frames; lines that were neither text nor a good frame
    std::string begin, final_line;
};

BinResult decodeBget(const std::string& raw, uint8_t flip = 0) {
    BinResult g;
    uint32_t next = 0;
    for (const auto& l : splitLines(raw)) {
        if (starts(l, "begin ")) {
            g.begin = l;
            next = static_cast<uint32_t>(std::stoul(l.substr(l.find("offset=") + 7)));
            continue;
        }
        uint32_t off = 0;
        std::string payload;
        if (!l.empty() && static_cast<uint8_t>(l[0]) == 0x02) {
            if (decodeFrame(l, off, payload, flip) && off == next) {
                g.data += payload;
                next += static_cast<uint32_t>(payload.size());
                ++g.frames;
            } else {
                ++g.bad;
            }
            continue;
        }
        g.final_line = l;
        if (starts(l, "ok get")) {
            const std::string crc = l.substr(l.find("crc=") + 4, 8);
            g.ok = !g.begin.empty() && g.bad == 0 &&
                   std::stoul(crc, nullptr, 16) == refCrc32(g.data);
        }
    }
    return g;
}

std::string randomFile(size_t n, unsigned seed) {
    std::mt19937 rng(seed);
    std::string d(n, '\0');
    for (auto& c : d) c = static_cast<char>(rng());
    return d;
}

}  // namespace

TEST_CASE("bget: binary frames carry any bytes; the receiver's CRCs and offsets agree") {
    BinRig r;
    // every byte value, runs of the escaped ones, and random bytes
    std::string file;
    for (int k = 0; k < 256; ++k) file += static_cast<char>(k);
    file += std::string(300, '\n') + std::string(300, '\x1B') + std::string(300, '\x03');
    file += randomFile(5000, 21);
    r.target.files["LOG00001.TXT"] = file;
    const std::string raw = r.run("bget log00001.txt\n");
    const BinResult g = decodeBget(raw);
    CHECK(g.ok);
    CHECK(g.data == file);
    constexpr size_t kFrame = dfr::Protocol::kBinChunkBytes;
    CHECK(g.frames == int((file.size() + kFrame - 1) / kFrame));
    CHECK(starts(g.begin, "begin name=LOG00001.TXT offset=0 length=" + std::to_string(file.size()) +
                              " size=" + std::to_string(file.size()) +
                              " frames=" + std::to_string(kFrame)));
    // no frame is longer than the bound the ring is sized for
    for (const auto& l : splitLines(raw)) CHECK(l.size() + 1 <= dfr::Protocol::kMaxBinFrame);
    // resume from any offset, bounded lengths, an empty transfer
    for (uint32_t off : {1u, 511u, 512u, 513u, 1000u, uint32_t(file.size())}) {
        const BinResult p = decodeBget(r.run("bget LOG00001.TXT " + std::to_string(off) + "\n"));
        CHECK(p.ok);
        CHECK(p.data == file.substr(off));
    }
    const BinResult p = decodeBget(r.run("bget LOG00001.TXT 300 1100\n"));
    CHECK(p.ok);
    CHECK(p.data == file.substr(300, 1100));
    CHECK(p.frames == 3);
    // the same refusals as get
    CHECK(starts(r.run("bget NOPE.TXT\n"), "err not_found"));
    CHECK(starts(r.run("bget LOG00001.TXT 99999999\n"), "err bad_argument offset 99999999"));
    CHECK(starts(r.run("bget\n"), "err bad_argument get needs a file name"));
}

TEST_CASE("bget: payload is at least 0.9 of the wire bytes for card text") {
    BinRig r;
    std::string card;
    std::mt19937 rng(5);
    for (int k = 0; card.size() < 200000; ++k) {
        card += std::to_string(k) + "," + std::to_string(1000 + 25000 * k);
        for (int c = 0; c < 9; ++c) card += "," + std::to_string(int(rng() % 8192) - 4096);
        card += "*4F\n";
    }
    r.target.files["LOG00001.TXT"] = card;
    const std::string raw = r.run("bget LOG00001.TXT\n");
    const BinResult g = decodeBget(raw);
    REQUIRE(g.ok);
    CHECK(g.data == card);
    const double ratio = double(card.size()) / double(raw.size());
    MESSAGE("bget payload/wire for card text: " << ratio);
    CHECK(ratio >= 0.9);
}

TEST_CASE("bget: a frame is never a command, even when its file holds commands") {
    // What the recorder sends, fed back to a recorder's input (an echoing
    // terminal): a frame is one line with non-printable bytes, never a command,
    // and neither Ctrl-C, Ctrl-U nor a line end inside it cuts it short.
    BinRig r;
    std::string evil;
    for (int k = 0; k < 30; ++k) {
        evil += "rm X.TXT\n\x15rm X.TXT\r\x03start\nstop\r\n\x18rate 100\n";
    }
    r.target.files["EVIL.TXT"] = evil;
    const std::string raw = r.run("bget EVIL.TXT\n");
    REQUIRE(decodeBget(raw).data == evil);
    std::string frames;
    for (const auto& l : splitLines(raw)) {
        if (!l.empty() && static_cast<uint8_t>(l[0]) == 0x02) frames += l + "\n";
    }
    REQUIRE(!frames.empty());
    BinRig echo;
    echo.target.files["X.TXT"] = "keep";
    const bool was_recording = echo.target.recording;
    const auto replies = splitLines(echo.run(frames));
    CHECK(echo.target.files.count("X.TXT") == 1);
    CHECK(echo.target.deletes == 0);
    CHECK(echo.target.starts == 0);
    CHECK(echo.target.stops == 0);
    CHECK(echo.target.rate_sets == 0);
    CHECK(echo.target.recording == was_recording);
    CHECK(replies.size() == size_t(decodeBget(raw).frames));  // one err line per frame
    for (const auto& l : replies) CHECK((starts(l, "err too_long") || starts(l, "err garbage")));
}

TEST_CASE("bget: every flipped bit and every lost byte of a frame is caught; the next frame is whole") {
    BinRig r;
    constexpr size_t kFrame = dfr::Protocol::kBinChunkBytes;
    const std::string file = randomFile(2 * kFrame - 40, 22) + std::string(40, '\n');
    r.target.files["A.TXT"] = file;
    const std::string raw = r.run("bget A.TXT 0 " + std::to_string(2 * kFrame) + "\n");
    std::vector<std::string> lines = splitLines(raw);
    REQUIRE(lines.size() == 4);  // begin, two frames, ok
    const std::string first = lines[1] + "\n", second = lines[2] + "\n";
    int variants = 0;
    for (size_t pos = 0; pos < first.size(); ++pos) {
        std::vector<std::string> damaged;
        for (int bit = 0; bit < 8; ++bit) {
            std::string d = first;
            d[pos] = static_cast<char>(d[pos] ^ (1 << bit));
            damaged.push_back(d);
        }
        std::string d = first;
        d.erase(pos, 1);
        damaged.push_back(d);
        for (const auto& dmg : damaged) {
            ++variants;
            // the receiver splits on line ends: the damaged frame must not
            // decode as the first frame, and the second must still decode
            const auto got = splitLines(dmg + second);
            uint32_t off = 0;
            std::string payload;
            bool first_ok = false, second_ok = false;
            for (const auto& l : got) {
                if (decodeFrame(l, off, payload)) {
                    if (off == 0 && payload == file.substr(0, kFrame)) first_ok = true;
                    if (off == kFrame && payload == file.substr(kFrame, kFrame)) second_ok = true;
                }
            }
            CAPTURE(pos);
            CHECK_FALSE(first_ok);
            // (a lost or damaged line end merges the two frames: both lost, caught)
            const bool hit_line_end = pos == first.size() - 1;
            CHECK(second_ok == !hit_line_end);
        }
    }
    MESSAGE("damaged frames tried: " << variants);
}

TEST_CASE("bget: Ctrl-C stops it; the abort line and held input are as for get") {
    BinRig r;
    r.target.files["BIG.TXT"] = std::string(1u << 20, '\n');  // every byte escaped
    r.port.send("bget BIG.TXT\n");
    for (int i = 0; i < 5; ++i) r.proto.poll();
    const std::string raw = r.run("id\n\x03");
    const BinResult g = decodeBget(raw);
    CHECK(g.bad == 0);
    CHECK(g.data.size() < 20 * dfr::Protocol::kBinChunkBytes);
    const auto lines = splitLines(raw);
    REQUIRE(lines.size() >= 2);
    CHECK(lines[lines.size() - 2] == "err aborted get BIG.TXT stopped at offset " +
                                         std::to_string(g.data.size()) + " (Ctrl-C)");
    CHECK(starts(lines.back(), "ok id "));
}

TEST_CASE("bget: a slow port gets every frame whole (the ring waits for room)") {
    BinRig r;
    const std::string file = randomFile(3000, 23);
    r.target.files["SLOW.TXT"] = file;
    r.port.space_per_call = 7;
    const BinResult g = decodeBget(r.run("bget SLOW.TXT\nid\n"));
    CHECK(g.ok);
    CHECK(g.data == file);
    CHECK(starts(g.final_line, "ok id "));
}

// ---------------------------------------------------------------------------
// Frames of any size up to bget_max, asked for with FRAME (flipped: every
// byte XOR 0x80 before the stuffing).

namespace {

constexpr uint8_t kFlip = 0x80;

std::string cardText(size_t n, unsigned seed) {
    std::string card;
    std::mt19937 rng(seed);
    for (int k = 0; card.size() < n; ++k) {
        card += std::to_string(k) + "," + std::to_string(1000 + 25000 * k);
        for (int c = 0; c < 9; ++c) card += "," + std::to_string(int(rng() % 8192) - 4096);
        card += "*4F\n";
    }
    return card;
}

}  // namespace

TEST_CASE("bget FRAME: frames of the size asked for, flipped, any bytes; LENGTH - is to the end") {
    BinRig r;
    std::string file;
    for (int k = 0; k < 256; ++k) file += static_cast<char>(k);
    file += std::string(300, '\n') + std::string(300, char(0x8A)) + std::string(300, char(0x9B));
    file += randomFile(40000, 31);
    r.target.files["LOG00001.TXT"] = file;
    for (uint32_t frame : {1u, 100u, 512u, 513u, 4096u, 16384u}) {
        CAPTURE(frame);
        const std::string raw = r.run("bget LOG00001.TXT 0 - " + std::to_string(frame) + "\n");
        const BinResult g = decodeBget(raw, kFlip);
        CHECK(g.ok);
        CHECK(g.data == file);
        CHECK(g.frames == int((file.size() + frame - 1) / frame));
        CHECK(g.begin == "begin name=LOG00001.TXT offset=0 length=" + std::to_string(file.size()) +
                             " size=" + std::to_string(file.size()) +
                             " frames=" + std::to_string(frame) + " flip=128");
        for (const auto& l : splitLines(raw)) {
            if (static_cast<uint8_t>(l[0]) == 0x02) CHECK(l.size() + 1 <= 2 + 2 * (10 + frame));
        }
        // not readable as unflipped frames
        CHECK(decodeBget(raw).frames == 0);
    }
    // offsets, a bounded length, an empty transfer
    for (uint32_t off : {1u, 511u, 4097u, uint32_t(file.size())}) {
        const BinResult p =
            decodeBget(r.run("bget LOG00001.TXT " + std::to_string(off) + " - 4096\n"), kFlip);
        CHECK(p.ok);
        CHECK(p.data == file.substr(off));
    }
    const BinResult p = decodeBget(r.run("bget LOG00001.TXT 300 9000 4096\n"), kFlip);
    CHECK(p.ok);
    CHECK(p.data == file.substr(300, 9000));
    CHECK(p.frames == 3);
    // `-` also works without FRAME (unflipped 512-byte frames), and for get
    const BinResult q = decodeBget(r.run("bget LOG00001.TXT 1000 -\n"));
    CHECK(q.ok);
    CHECK(q.data == file.substr(1000));
    CHECK(starts(r.run("get LOG00001.TXT 40000 -\n"), "begin name=LOG00001.TXT offset=40000 length=" +
                                                         std::to_string(file.size() - 40000)));
}

TEST_CASE("bget FRAME: sizes outside 1..bget_max, extra words and FRAME on get are refused") {
    BinRig r;
    r.target.files["A.TXT"] = "hello";
    for (const char* bad : {"0", "16385", "4k", "-1", "99999999999"}) {
        CHECK(r.run(std::string("bget A.TXT 0 - ") + bad + "\n") ==
              std::string("err bad_argument FRAME must be a frame size from 1 to 16384 bytes, got \"") +
                  bad + "\"\n");
    }
    CHECK(starts(r.run("bget A.TXT 0 - 512 1\n"), "err bad_argument too many words"));
    CHECK(r.run("get A.TXT 0 - 512\n") ==
          "err bad_argument too many arguments: get NAME [OFFSET [LENGTH]]\n");
    CHECK(starts(r.run("bget A.TXT 0 x 512\n"),
                 "err bad_argument LENGTH must be a positive decimal byte count or -, got \"x\""));
    const BinResult g = decodeBget(r.run("bget A.TXT 0 - 16384\n"), kFlip);
    CHECK(g.ok);
    CHECK(g.data == "hello");
    CHECK(r.target.files["A.TXT"] == "hello");
    static_assert(dfr::Protocol::kBinMaxFrameBytes == 16384, "the test names the limit");
}

TEST_CASE("bget FRAME: card text needs no escape; payload/wire above 0.99") {
    BinRig r;
    const std::string card = cardText(200000, 5);
    r.target.files["LOG00001.TXT"] = card;
    const std::string raw = r.run("bget LOG00001.TXT 0 - 16384\n");
    const BinResult g = decodeBget(raw, kFlip);
    REQUIRE(g.ok);
    CHECK(g.data == card);
    size_t frame_bytes = 0, escapes = 0;
    for (const auto& l : splitLines(raw)) {
        if (l.empty() || static_cast<uint8_t>(l[0]) != 0x02) continue;
        frame_bytes += l.size() + 1;
        for (char c : l) escapes += c == '\x1B';
    }
    const double ratio = double(card.size()) / double(raw.size());
    MESSAGE("bget FRAME=16384 payload/wire for card text: " << ratio << ", escapes " << escapes);
    CHECK(ratio >= 0.99);
    CHECK(escapes <= 2 * 13);  // at most the headers and CRCs of the 13 frames
}

TEST_CASE("bget FRAME: a big frame is never a command, even when its file holds commands") {
    BinRig r;
    std::string evil;
    for (int k = 0; k < 200; ++k) evil += "rm X.TXT\n\x15rm X.TXT\r\x03start\nstop\r\n\x18rate 100\n";
    r.target.files["EVIL.TXT"] = evil;
    const std::string raw = r.run("bget EVIL.TXT 0 - 2048\n");
    REQUIRE(decodeBget(raw, kFlip).data == evil);
    std::string frames;
    for (const auto& l : splitLines(raw)) {
        if (!l.empty() && static_cast<uint8_t>(l[0]) == 0x02) frames += l + "\n";
    }
    BinRig echo;
    echo.target.files["X.TXT"] = "keep";
    const auto replies = splitLines(echo.run(frames));
    CHECK(echo.target.files.count("X.TXT") == 1);
    CHECK(echo.target.deletes + echo.target.starts + echo.target.stops + echo.target.rate_sets == 0);
    CHECK(replies.size() == size_t(decodeBget(raw, kFlip).frames));
    for (const auto& l : replies) CHECK((starts(l, "err too_long") || starts(l, "err garbage")));
}

TEST_CASE("bget FRAME: every flipped bit and every lost byte of a big frame is caught") {
    BinRig r;
    constexpr size_t kFrame = 1024;
    const std::string file = randomFile(kFrame, 32) + cardText(kFrame, 3).substr(0, kFrame);
    r.target.files["A.TXT"] = file;
    const std::string raw = r.run("bget A.TXT 0 - 1024\n");
    const std::vector<std::string> lines = splitLines(raw);
    REQUIRE(lines.size() == 4);  // begin, two frames, ok
    const std::string first = lines[1] + "\n", second = lines[2] + "\n";
    int variants = 0, caught = 0;
    for (size_t pos = 0; pos < first.size(); ++pos) {
        std::vector<std::string> damaged;
        for (int bit = 0; bit < 8; ++bit) {
            std::string d = first;
            d[pos] = static_cast<char>(d[pos] ^ (1 << bit));
            damaged.push_back(d);
        }
        std::string d = first;
        d.erase(pos, 1);
        damaged.push_back(d);
        for (const auto& dmg : damaged) {
            ++variants;
            bool first_ok = false, second_ok = false;
            for (const auto& l : splitLines(dmg + second)) {
                uint32_t off = 0;
                std::string payload;
                if (decodeFrame(l, off, payload, kFlip)) {
                    if (off == 0 && payload == file.substr(0, kFrame)) first_ok = true;
                    if (off == kFrame && payload == file.substr(kFrame)) second_ok = true;
                }
            }
            CAPTURE(pos);
            CHECK_FALSE(first_ok);
            caught += !first_ok;
            CHECK(second_ok == (pos != first.size() - 1));
        }
    }
    MESSAGE("damaged big frames tried: " << variants << ", caught " << caught);
    CHECK(caught == variants);
}

TEST_CASE("bget FRAME: Ctrl-C inside a frame ends it with its line end; abort line as for get") {
    BinRig r;
    r.target.files["BIG.TXT"] = std::string(1u << 20, '\n');
    r.port.send("bget BIG.TXT 0 - 16384\n");
    for (int i = 0; i < 5; ++i) r.proto.poll();  // a few sectors of the first frame
    const std::string raw = r.run("id\n\x03");
    const auto lines = splitLines(raw);
    REQUIRE(lines.size() == 4);  // begin, the cut frame, err aborted, ok id
    CHECK(static_cast<uint8_t>(lines[1][0]) == 0x02);
    uint32_t off = 0;
    std::string payload;
    CHECK_FALSE(decodeFrame(lines[1], off, payload, kFlip));
    CHECK(starts(lines[2], "err aborted get BIG.TXT stopped at offset "));
    CHECK(starts(lines[3], "ok id "));
}

TEST_CASE("bget FRAME: a failed read inside a frame ends it, then err io") {
    BinRig r;
    r.target.files["BAD.TXT"] = randomFile(20000, 33);
    r.target.fail_read_at = 5000;
    const auto lines = splitLines(r.run("bget BAD.TXT 0 - 4096\n"));
    REQUIRE(lines.size() == 4);  // begin, one whole frame, the cut one, err io
    uint32_t off = 0;
    std::string payload;
    CHECK(decodeFrame(lines[1], off, payload, kFlip));
    CHECK(payload == r.target.files["BAD.TXT"].substr(0, 4096));
    CHECK_FALSE(decodeFrame(lines[2], off, payload, kFlip));
    CHECK(starts(lines[3], "err io reading BAD.TXT failed at offset "));
}

TEST_CASE("bget FRAME: stream lines only between frames; a slow port gets every frame whole") {
    BinRig r;
    const std::string file = randomFile(50000, 34);
    r.target.files["SLOW.TXT"] = file;
    r.target.seq = 10;
    r.port.space_per_call = 7;
    CHECK(starts(r.run("stream 1\n"), "ok stream every=1\n"));
    std::string raw;
    r.port.send("bget SLOW.TXT 0 - 8192\n");
    for (int i = 0; i < 2000000 && !(r.port.inputDone() && r.proto.idle()); ++i) {
        if (i % 50 == 0) ++r.target.seq;  // a new sample now and then
        r.proto.poll();
    }
    raw = r.port.out;
    r.port.out.clear();
    r.run("stream 0\n");
    const BinResult g = decodeBget(raw, kFlip);
    CHECK(g.ok);
    CHECK(g.data == file);
    int stream_lines = 0;
    for (const auto& l : splitLines(raw)) stream_lines += starts(l, "s ");
    MESSAGE("stream lines between frames: " << stream_lines);
    CHECK(stream_lines > 0);
}
