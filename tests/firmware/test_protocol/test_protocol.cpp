// The command protocol against a fake recorder: replies, errors for every
// kind of bad input, chunked transfers with CRCs checked independently,
// resume, abort, back-pressure, live stream.
#include <doctest.h>

#include "../support/ref_crc32.h"
#include "../support/ref_line_checksum.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "fake_target.h"
#include "protocol.h"

namespace {


struct Rig {
    FakeTarget target;
    FakePort port;
    dfr::Protocol proto{target, port};

    // Send text and poll until everything is read and answered.
    std::vector<std::string> cmd(const std::string& text, int max_polls = 100000) {
        port.send(text);
        for (int i = 0; i < max_polls; ++i) {
            proto.poll();
            if (port.inputDone() && proto.idle()) break;
        }
        return port.takeLines();
    }
};

std::vector<std::string> words(const std::string& line) {
    std::istringstream is(line);
    std::vector<std::string> w;
    for (std::string s; is >> s;) w.push_back(s);
    return w;
}

std::string key(const std::string& line, const std::string& k) {
    for (const auto& w : words(line)) {
        if (w.rfind(k + "=", 0) == 0) return w.substr(k.size() + 1);
    }
    return "<missing " + k + ">";
}

bool starts(const std::string& s, const std::string& prefix) { return s.rfind(prefix, 0) == 0; }

std::string makeFile(size_t n, unsigned seed) {
    std::mt19937 rng(seed);
    std::string d(n, '\0');
    for (auto& c : d) c = static_cast<char>(rng());  // binary too: hex must carry any byte
    return d;
}

// Decode a get reply: check every chunk's CRC and contiguity, return the bytes.
struct GetResult {
    bool ok = false;
    std::string data;
    uint32_t first_offset = 0;
    int chunks = 0;
    std::string final_line;
};

GetResult decodeGet(const std::vector<std::string>& lines) {
    GetResult g;
    bool began = false;
    uint32_t next = 0;
    for (const auto& l : lines) {
        if (starts(l, "begin ")) {
            began = true;
            g.first_offset = static_cast<uint32_t>(std::stoul(key(l, "offset")));
            next = g.first_offset;
        } else if (starts(l, "data ")) {
            const auto w = words(l);
            REQUIRE(w.size() == 4);
            REQUIRE(std::stoul(w[1]) == next);
            std::string bytes;
            REQUIRE(w[3].size() % 2 == 0);
            for (size_t k = 0; k < w[3].size(); k += 2) {
                bytes += static_cast<char>(std::stoul(w[3].substr(k, 2), nullptr, 16));
            }
            REQUIRE(std::stoul(w[2], nullptr, 16) == refCrc32(bytes));
            REQUIRE(bytes.size() <= dfr::Protocol::kChunkBytes);
            g.data += bytes;
            next += static_cast<uint32_t>(bytes.size());
            ++g.chunks;
        } else if (starts(l, "ok get")) {
            g.final_line = l;
            g.ok = began && std::stoul(key(l, "crc"), nullptr, 16) == refCrc32(g.data) &&
                   std::stoul(key(l, "length")) == g.data.size();
        } else {
            g.final_line = l;
        }
    }
    return g;
}

}  // namespace

TEST_CASE("id, help, status, rate, stream: one ok line each") {
    Rig r;
    auto out = r.cmd("id\n");
    REQUIRE(out.size() == 1);
    CHECK(starts(out[0], "ok id "));
    CHECK(key(out[0], "fw") == "9.8.7");
    CHECK(key(out[0], "protocol") == "1");

    out = r.cmd("HELP\r\n");
    REQUIRE(out.size() == 1);
    CHECK(starts(out[0], "ok help"));

    r.target.seq = 1234;
    out = r.cmd("status\n");
    REQUIRE(out.size() == 1);
    CHECK(starts(out[0], "ok status "));
    CHECK(key(out[0], "rec") == "1");
    CHECK(key(out[0], "seq") == "1234");
    CHECK(key(out[0], "rate_hz") == "40");
    CHECK(key(out[0], "buf_hwm") == "0");
    CHECK(out[0].size() < dfr::Protocol::kMaxOutLine);

    // The longest status line possible fits whole (nothing cut off the end).
    r.target.huge_status = true;
    out = r.cmd("status\n");
    REQUIRE(out.size() == 1);
    CHECK(key(out[0], "uptime_us") == "18446744073709551615");
    CHECK(key(out[0], "stream") == "0");
    CHECK(out[0].size() < dfr::Protocol::kMaxOutLine);
    r.target.huge_status = false;

    out = r.cmd("rate\n");
    REQUIRE(out.size() == 1);
    CHECK(key(out[0], "hz") == "40");
    out = r.cmd("rate 100\n");
    REQUIRE(out.size() == 1);
    CHECK(key(out[0], "hz") == "100");
    CHECK(r.target.rate == 100);
}

TEST_CASE("start and stop change the state once and refuse a repeat") {
    Rig r;
    auto out = r.cmd("stop\n");
    REQUIRE(out.size() == 1);
    CHECK(starts(out[0], "ok stop"));
    CHECK_FALSE(r.target.recording);
    out = r.cmd("stop\n");
    REQUIRE(out.size() == 1);
    CHECK(starts(out[0], "err state "));
    out = r.cmd("start\n");
    REQUIRE(out.size() == 1);
    CHECK(starts(out[0], "ok start"));
    CHECK(key(out[0], "session") == "2");
    out = r.cmd("start\n");
    REQUIRE(out.size() == 1);
    CHECK(starts(out[0], "err state already recording"));
    CHECK(r.target.starts == 1);
    CHECK(r.target.stops == 1);
}

TEST_CASE("list: one file line per file, then ok with the count") {
    Rig r;
    r.target.files["LOG00001.TXT"] = "abc";
    r.target.files["LOG00002.TXT"] = std::string(70000, 'x');
    auto out = r.cmd("ls\n");
    REQUIRE(out.size() == 3);
    CHECK(out[0] == "file LOG00001.TXT 3");
    CHECK(out[1] == "file LOG00002.TXT 70000");
    CHECK(out[2] == "ok list files=2");
    r.target.files.clear();
    out = r.cmd("list\n");
    REQUIRE(out.size() == 1);
    CHECK(out[0] == "ok list files=0");
}

TEST_CASE("get: chunked transfer whose CRCs the receiver recomputes") {
    Rig r;
    const std::string file = makeFile(1000, 1);
    r.target.files["LOG00001.TXT"] = file;
    const auto out = r.cmd("get log00001.txt\n");  // names are case-insensitive
    const GetResult g = decodeGet(out);
    CHECK(g.ok);
    CHECK(g.data == file);
    CHECK(g.chunks == (1000 + 63) / 64);
    CHECK(starts(out.front(), "begin name=LOG00001.TXT offset=0 length=1000 size=1000"));
}

TEST_CASE("get: resume from an offset and a bounded length") {
    Rig r;
    const std::string file = makeFile(777, 2);
    r.target.files["A.TXT"] = file;
    for (uint32_t off : {0u, 1u, 63u, 64u, 65u, 500u, 776u}) {
        const GetResult g = decodeGet(r.cmd("get A.TXT " + std::to_string(off) + "\n"));
        CHECK(g.ok);
        CHECK(g.first_offset == off);
        CHECK(g.data == file.substr(off));
    }
    const GetResult g = decodeGet(r.cmd("get A.TXT 100 50\n"));
    CHECK(g.ok);
    CHECK(g.data == file.substr(100, 50));
    // LENGTH beyond the end is clipped to the end.
    const GetResult g2 = decodeGet(r.cmd("get A.TXT 700 5000\n"));
    CHECK(g2.ok);
    CHECK(g2.data == file.substr(700));
    // Offset equal to the size: an empty, successful transfer.
    const GetResult g3 = decodeGet(r.cmd("get A.TXT 777\n"));
    CHECK(g3.ok);
    CHECK(g3.chunks == 0);
    CHECK(key(g3.final_line, "crc") == "00000000");
}

TEST_CASE("get: Ctrl-C stops a transfer; resumed from the last good offset it gives the file") {
    Rig r;
    const std::string file = makeFile(5000, 3);
    r.target.files["LOG00007.TXT"] = file;
    // Let a few chunks out, then the host sends Ctrl-C and a command.
    r.port.send("get LOG00007.TXT\n");
    for (int i = 0; i < 6; ++i) r.proto.poll();
    r.port.send("\x03status\n");
    for (int i = 0; i < 100 && !(r.port.inputDone() && r.proto.idle()); ++i) r.proto.poll();
    auto out = r.port.takeLines();
    GetResult part = decodeGet(out);
    CHECK_FALSE(part.ok);
    REQUIRE(out.size() >= 2);
    CHECK(out[out.size() - 2] == "err aborted get LOG00007.TXT stopped at offset " +
                                     std::to_string(part.data.size()) + " (Ctrl-C)");
    CHECK(starts(out.back(), "ok status"));
    REQUIRE(part.data.size() > 0);
    REQUIRE(part.data.size() < file.size());
    const GetResult rest = decodeGet(r.cmd("get LOG00007.TXT " + std::to_string(part.data.size()) +
                                           "\n"));
    CHECK(rest.ok);
    CHECK(part.data + rest.data == file);
    CHECK(r.proto.counters().aborted == 1);
}

TEST_CASE("get: Ctrl-C behind other input still stops a transfer; that input is kept") {
    Rig r;
    r.target.files["Q.TXT"] = makeFile(20000, 9);
    r.port.send("get Q.TXT\n");
    for (int i = 0; i < 3; ++i) r.proto.poll();
    r.port.send(std::string("\x91noise\nid\n\x03"));
    const auto out = r.cmd("");
    const GetResult g = decodeGet(out);
    CHECK_FALSE(g.ok);
    CHECK(g.data.size() < 20000);
    REQUIRE(out.size() >= 3);
    CHECK(starts(out[out.size() - 3], "err aborted get Q.TXT"));
    CHECK(starts(out[out.size() - 2], "err garbage"));
    CHECK(starts(out.back(), "ok id"));
}

TEST_CASE("get: Ctrl-C behind more input than is held still stops a long transfer at once") {
    // An unbounded get of a big pre-allocated file (issue 16: with more than
    // 64 bytes queued before the Ctrl-C it ran to the end, minutes of output).
    Rig r;
    r.target.files["BIG.TXT"] = std::string(8u << 20, '\0');
    r.port.send("get BIG.TXT\n");
    for (int i = 0; i < 3; ++i) r.proto.poll();
    std::string typed;
    for (int k = 0; k < 40; ++k) typed += "status\n";
    r.port.send(typed + "sta\x03id\n");
    std::vector<std::string> out;
    int polls = 0;
    for (; polls < 50 && !(r.port.inputDone() && r.proto.idle()); ++polls) {
        r.proto.poll();
        for (auto& l : r.port.takeLines()) out.push_back(l);
    }
    CHECK(polls < 20);  // a poll reads at most 64 bytes: 5 polls reach the Ctrl-C
    const GetResult g = decodeGet(out);
    CHECK(g.data.size() <= 20 * dfr::Protocol::kChunkBytes);
    REQUIRE(out.size() >= 3);
    CHECK(out[out.size() - 3] == "err aborted get BIG.TXT stopped at offset " +
                                     std::to_string(g.data.size()) + " (Ctrl-C)");
    CHECK(out[out.size() - 2] == "err overflow " + std::to_string(typed.size() + 3) +
                                     " bytes received during a reply were dropped (64 are "
                                     "held); nothing of them ran");
    CHECK(starts(out.back(), "ok id "));  // after the Ctrl-C a new line, parsed as ever
    CHECK(r.proto.counters().aborted == 1);
    CHECK(r.proto.counters().overflows == 1);
}

TEST_CASE("get: input past the held bytes is dropped, said once, and the line it cut ignored") {
    Rig r;
    const std::string file = makeFile(3000, 12);
    r.target.files["P.TXT"] = file;
    r.port.send("get P.TXT\n");
    r.proto.poll();
    std::string typed;
    for (int k = 0; k < 30; ++k) typed += "id\n";
    auto out = r.cmd(typed + "sta");  // the reply ends with "sta" of a line cut in two
    const GetResult g = decodeGet(out);
    CHECK(g.ok);
    CHECK(g.data == file);  // the transfer itself is whole
    REQUIRE(out.size() >= 2);
    CHECK(starts(out[out.size() - 2], "ok get"));
    CHECK(out.back() == "err overflow " + std::to_string(typed.size() + 3) +
                            " bytes received during a reply were dropped (64 are held); "
                            "nothing of them ran");
    // the rest of the cut line is ignored (it could be half of any command),
    // the next line runs; no `ok id` of the dropped ones ever comes
    out = r.cmd("tus\nid\n");
    REQUIRE(out.size() == 1);
    CHECK(starts(out[0], "ok id "));
    // exactly 64 held bytes are not an overflow: they all run after the reply
    r.port.send("get P.TXT\n");
    r.proto.poll();
    std::string held;
    for (int k = 0; k < 8; ++k) held += "status\n";  // 56 bytes
    held += "ping\nid\n";                            // 64 in all
    REQUIRE(held.size() == 64);
    out = r.cmd(held);
    CHECK(decodeGet(out).ok);
    CHECK(std::count_if(out.begin(), out.end(),
                        [](const std::string& l) { return starts(l, "ok status "); }) == 8);
    CHECK(starts(out.back(), "ok id "));
    CHECK(r.proto.counters().overflows == 1);
}

TEST_CASE("get: Ctrl-C during a transfer also discards the held line typed so far") {
    Rig r;
    r.target.files["Q.TXT"] = makeFile(20000, 13);
    r.port.send("get Q.TXT\n");
    for (int i = 0; i < 3; ++i) r.proto.poll();
    const auto out = r.cmd("id\nsta\x03tus\n");
    REQUIRE(out.size() >= 3);
    CHECK(starts(out[out.size() - 3], "err aborted get Q.TXT"));
    CHECK(starts(out[out.size() - 2], "ok id "));
    CHECK(out.back() == "err unknown_command \"tus\" (type help)");  // not "statu..."
}

TEST_CASE("get: other input during a transfer waits for its end (pipelined commands, noise)") {
    Rig r;
    const std::string file = makeFile(3000, 8);
    r.target.files["P.TXT"] = file;
    r.port.send("get P.TXT\n");
    for (int i = 0; i < 3; ++i) r.proto.poll();
    r.port.send(std::string("id\n\x81noise\nlist\n"));
    const auto out = r.cmd("");
    const GetResult g = decodeGet(out);
    CHECK(g.ok);
    CHECK(g.data == file);
    REQUIRE(out.size() >= 5);
    CHECK(starts(out[out.size() - 5], "ok get"));
    CHECK(starts(out[out.size() - 4], "ok id"));
    CHECK(starts(out[out.size() - 3], "err garbage"));
    CHECK(out[out.size() - 2] == "file P.TXT 3000");
    CHECK(out.back() == "ok list files=1");
}

TEST_CASE("get: a card read error ends the transfer with an err line") {
    Rig r;
    r.target.files["B.TXT"] = makeFile(300, 4);
    r.target.fail_read_at = 128;
    const auto out = r.cmd("get B.TXT\n");
    REQUIRE(out.size() >= 2);
    CHECK(out.back() == "err io reading B.TXT failed at offset 128");
    CHECK(decodeGet(out).data == r.target.files["B.TXT"].substr(0, 128));
}

TEST_CASE("delete: removes a file, refuses the one being written and missing ones") {
    Rig r;
    r.target.files["OLD.TXT"] = "x";
    r.target.files["LOG00003.TXT"] = "y";
    r.target.writing = "LOG00003.TXT";
    auto out = r.cmd("delete old.txt\n");
    REQUIRE(out.size() == 1);
    CHECK(out[0] == "ok delete name=OLD.TXT");
    CHECK(r.target.files.count("OLD.TXT") == 0);
    out = r.cmd("rm LOG00003.TXT\n");
    REQUIRE(out.size() == 1);
    CHECK(starts(out[0], "err busy "));
    out = r.cmd("del OLD.TXT\n");
    REQUIRE(out.size() == 1);
    CHECK(starts(out[0], "err not_found no such file: \"OLD.TXT\""));
    CHECK(r.target.files.count("LOG00003.TXT") == 1);
}

TEST_CASE("every command with bad arguments gets one clear err line and changes nothing") {
    Rig r;
    r.target.files["A.TXT"] = "hello";
    const char* bad[][2] = {
        {"id x", "bad_argument id takes no arguments"},
        {"status now", "bad_argument status takes no arguments"},
        {"help me", "bad_argument help takes no arguments"},
        {"list -l", "bad_argument list takes no arguments"},
        {"start 1", "bad_argument start takes no arguments"},
        {"stop please", "bad_argument stop takes no arguments"},
        {"get", "bad_argument get needs a file name"},
        {"get A.TXT 1 2 3", "bad_argument too many arguments"},
        {"get ../etc/passwd", "bad_argument not an 8.3 file name: \"../etc/passwd\""},
        {"get TOOLONGNAME.TXT", "bad_argument not an 8.3 file name"},
        {"get A.TEXT", "bad_argument not an 8.3 file name"},
        {"get A..TXT", "bad_argument not an 8.3 file name"},
        {"get .TXT", "bad_argument not an 8.3 file name"},
        {"get A.TXT -1", "bad_argument OFFSET must be a decimal byte count, got \"-1\""},
        {"get A.TXT 0x10", "bad_argument OFFSET must be a decimal byte count"},
        {"get A.TXT 99999999999", "bad_argument OFFSET must be a decimal byte count"},
        {"get A.TXT 6", "bad_argument offset 6 is past the end of A.TXT (size 5)"},
        {"get A.TXT 0 0", "bad_argument LENGTH must be a positive decimal byte count"},
        {"get A.TXT 0 ten", "bad_argument LENGTH must be a positive"},
        {"get NOPE.TXT", "not_found no such file: \"NOPE.TXT\""},
        {"delete", "bad_argument delete takes exactly one file name"},
        {"delete A.TXT B.TXT", "bad_argument delete takes exactly one file name"},
        {"delete a/b", "bad_argument not an 8.3 file name"},
        {"rate 9", "bad_argument rate must be an integer from 10 to 400 Hz, got \"9\""},
        {"rate 401", "bad_argument rate must be an integer from 10 to 400 Hz"},
        {"rate 40.5", "bad_argument rate must be an integer"},
        {"rate fast", "bad_argument rate must be an integer"},
        {"rate 40 50", "bad_argument too many arguments: rate [HZ]"},
        {"stream maybe", "bad_argument stream takes on, off or N"},
        {"stream 1001", "bad_argument stream takes on, off or N"},
        {"stream on off", "bad_argument too many arguments: stream"},
        {"a b c d e f", "bad_argument too many words"},
        {"frobnicate", "unknown_command \"frobnicate\" (type help)"},
        {"GET", "bad_argument get needs a file name"},
    };
    for (const auto& b : bad) {
        CAPTURE(b[0]);
        const auto out = r.cmd(std::string(b[0]) + "\n");
        REQUIRE(out.size() == 1);
        CHECK(starts(out[0], std::string("err ") + b[1]));
    }
    CHECK(r.target.files.size() == 1);
    CHECK(r.target.rate == 40);
    CHECK(r.target.recording);
    CHECK(r.target.rate_sets == 0);
    CHECK(r.target.deletes == 0);
    CHECK(r.proto.counters().bad_args + r.proto.counters().unknown == sizeof(bad) / sizeof(bad[0]) - 1);
}

TEST_CASE("garbage and overlong lines: one err line each, with line number and detail") {
    Rig r;
    auto out = r.cmd(std::string("sta\x80tus\n"));
    REQUIRE(out.size() == 1);
    CHECK(out[0] == "err garbage line 1: byte 0x80 at column 4 is not printable ASCII; line ignored");
    out = r.cmd(std::string(500, 'q') + "\n");
    REQUIRE(out.size() == 1);
    CHECK(out[0] == "err too_long line 2: 500 characters, the limit is 96; line ignored");
    out = r.cmd("id\n");
    REQUIRE(out.size() == 1);
    CHECK(starts(out[0], "ok id"));
    // Blank lines and lines of spaces are silently ignored.
    out = r.cmd("\n\r\n   \n");
    CHECK(out.empty());
}

TEST_CASE("random bytes: every reply is a known line kind, one per line, state untouched") {
    Rig r;
    r.target.files["LOG00001.TXT"] = makeFile(200, 5);
    std::mt19937 rng(99);
    std::string in;
    // Random bytes, but no valid command can be formed by chance that changes
    // state (start/stop/rate/delete need exact words; the odds are nil).
    for (int i = 0; i < 200000; ++i) {
        const uint32_t v = rng();
        in += (v % 50 == 0) ? '\n' : static_cast<char>(v >> 8);
    }
    size_t expect_min_lines = 0;
    for (char c : in) expect_min_lines += (c == '\n' || c == '\r');
    uint64_t seq_before = 0;
    r.port.send(in);
    int polls = 0;
    while (!(r.port.inputDone() && r.proto.idle()) && polls < 1000000) {
        r.target.seq++;  // the recorder keeps sampling between polls
        r.proto.poll();
        ++polls;
        CHECK_FALSE(r.target.seq == seq_before);
        seq_before = r.target.seq;
    }
    const auto out = r.port.takeLines();
    REQUIRE(r.port.inputDone());
    CHECK(out.size() > 1000);
    CHECK(out.size() <= expect_min_lines);
    for (const auto& l : out) {
        const bool known = starts(l, "err garbage line ") || starts(l, "err too_long line ") ||
                           starts(l, "err unknown_command ") || starts(l, "err bad_argument ") ||
                           starts(l, "err checksum line ");
        if (!known) FAIL_CHECK(l);
        REQUIRE(l.size() < dfr::Protocol::kMaxOutLine);
    }
    CHECK(r.target.recording);
    CHECK(r.target.rate == 40);
    CHECK(r.target.files.size() == 1);
    CHECK(r.proto.counters().errors == out.size());
    // Still answering normally afterwards.
    r.cmd("\n");  // ends the random tail (one more err line, or none)
    const auto after = r.cmd("status\n");
    REQUIRE(after.size() == 1);
    CHECK(starts(after[0], "ok status"));
}

TEST_CASE("a slow port: nothing is lost, input waits for room (back-pressure)") {
    Rig r;
    const std::string file = makeFile(3000, 6);
    r.target.files["SLOW.TXT"] = file;
    r.port.space_per_call = 7;  // a few bytes per poll
    const auto out = r.cmd("get SLOW.TXT\nid\nstatus\nlist\n", 1000000);
    const GetResult g = decodeGet(out);
    CHECK(g.ok);
    CHECK(g.data == file);
    REQUIRE(out.size() >= 5);
    CHECK(starts(out[out.size() - 5], "ok get"));
    CHECK(starts(out[out.size() - 4], "ok id "));
    CHECK(starts(out[out.size() - 3], "ok status "));
    CHECK(starts(out[out.size() - 2], "file SLOW.TXT 3000"));
    CHECK(out.back() == "ok list files=1");
}

TEST_CASE("stream: sample lines with seq, every Nth, and off") {
    Rig r;
    auto out = r.cmd("stream on\n");
    REQUIRE(out.size() == 1);
    CHECK(out[0] == "ok stream every=1");
    for (int i = 0; i < 10; ++i) {
        r.target.seq++;
        r.proto.poll();
    }
    out = r.port.takeLines();
    REQUIRE(out.size() == 10);
    for (size_t i = 0; i < out.size(); ++i) {
        const auto w = words(out[i]);
        REQUIRE(w.size() == 12);
        CHECK(w[0] == "s");
        CHECK(std::stoul(w[1]) == i);
        CHECK(w[8] == "-32766");
    }
    out = r.cmd("stream 5\n");
    REQUIRE(out.size() == 1);
    for (int i = 0; i < 20; ++i) {
        r.target.seq++;
        r.proto.poll();
    }
    out = r.port.takeLines();
    REQUIRE(out.size() == 4);
    CHECK(std::stoul(words(out[1])[1]) - std::stoul(words(out[0])[1]) == 5);
    out = r.cmd("stream off\n");
    REQUIRE(out.size() == 1);
    CHECK(out[0] == "ok stream every=0");
    for (int i = 0; i < 5; ++i) {
        r.target.seq++;
        r.proto.poll();
    }
    CHECK(r.port.takeLines().empty());
}

TEST_CASE("name and number helpers") {
    uint32_t v = 0;
    CHECK(dfr::protoParseU32("0", v));
    CHECK(v == 0);
    CHECK(dfr::protoParseU32("4294967295", v));
    CHECK(v == 4294967295u);
    CHECK_FALSE(dfr::protoParseU32("4294967296", v));
    CHECK_FALSE(dfr::protoParseU32("", v));
    CHECK_FALSE(dfr::protoParseU32("+1", v));
    CHECK_FALSE(dfr::protoParseU32("1 ", v));
    CHECK(dfr::protoValidName("LOG00001.TXT"));
    CHECK(dfr::protoValidName("a"));
    CHECK(dfr::protoValidName("ABCDEFGH.XYZ"));
    CHECK_FALSE(dfr::protoValidName("ABCDEFGHI"));
    CHECK_FALSE(dfr::protoValidName("A."));
    CHECK_FALSE(dfr::protoValidName("A B"));
    CHECK_FALSE(dfr::protoValidName(""));
}

namespace {

// The `h` payloads of a header reply, and its final line.
struct HeaderReply {
    std::vector<std::string> lines;
    std::string final_line;
    size_t other = 0;  // lines that are neither
};

HeaderReply headerOf(const std::vector<std::string>& out) {
    HeaderReply h;
    for (const auto& l : out) {
        if (starts(l, "h ")) {
            h.lines.push_back(l.substr(2));
        } else if (starts(l, "ok header") || starts(l, "err ")) {
            h.final_line = l;
        } else {
            ++h.other;
        }
    }
    return h;
}

// What the card writer puts on the card for `s`, newlines dropped.
std::vector<std::string> cardHeader(const dfr::SessionInfo& s) {
    std::vector<std::string> lines;
    char buf[256];
    for (uint8_t i = 0;; ++i) {
        const size_t n = dfr::formatHeaderLine(s, i, buf, sizeof(buf));
        if (n == 0) break;
        REQUIRE(buf[n - 1] == '\n');
        lines.emplace_back(buf, n - 1);
    }
    return lines;
}

}  // namespace

TEST_CASE("header: one h line per card header line, checksums valid, then ok; follows the rate") {
    Rig r;
    auto out = r.cmd("header\n");
    HeaderReply h = headerOf(out);
    CHECK(h.other == 0);
    CHECK(h.lines == cardHeader(r.target.headerInfo()));
    REQUIRE(h.lines.size() == 11);
    CHECK(out.back() == "ok header lines=11 rec=1 session=1");
    CHECK(starts(h.lines[0], "#DFR,format=1,session=1,fw="));
    CHECK(starts(h.lines[4], "#rate,nominal_hz=40*"));
    CHECK(starts(h.lines[10], "#data*"));
    size_t longest = 0;
    for (const auto& l : h.lines) {
        CHECK(refLineChecksumOk(l));
        longest = std::max(longest, l.size());
    }
    // The `#scale` line is the longest; with `h ` and '\n' it fits a reply line.
    CHECK(starts(h.lines[8], "#scale,ax=0.009806650,ay=0.009806650,az=0.009806650,gx=0.0001527163,"));
    CHECK(h.lines[8].size() == longest);
    CHECK(longest + 3 <= dfr::Protocol::kMaxOutLine);

    // While recording a rate change starts session 2: its header says 100 Hz.
    out = r.cmd("rate 100\nHDR\n");
    REQUIRE(out.size() == 13);
    CHECK(out[0] == "ok rate hz=100 rec=1");
    h = headerOf(out);
    CHECK(h.lines == cardHeader(r.target.headerInfo()));
    REQUIRE(h.lines.size() == 11);
    CHECK(h.lines[4].substr(0, h.lines[4].find('*')) == "#rate,nominal_hz=100");
    CHECK(refLineChecksumOk(h.lines[4]));
    CHECK(starts(h.lines[0], "#DFR,format=1,session=2,"));
    CHECK(out.back() == "ok header lines=11 rec=1 session=2");

    // Stopped: the header of the next session (its number is the next one).
    r.cmd("stop\n");
    out = r.cmd("header\n");
    CHECK(out.back() == "ok header lines=11 rec=0 session=3");
    CHECK(starts(out[0], "h #DFR,format=1,session=3,"));

    out = r.cmd("header now\n");
    REQUIRE(out.size() == 1);
    CHECK(out[0] == "err bad_argument header takes no arguments");
    CHECK(r.target.header_begins == 3);
}

TEST_CASE("header: Ctrl-C stops it at any line; held input runs after it; garbage around it") {
    for (int stop_after = 0; stop_after <= 11; ++stop_after) {
        CAPTURE(stop_after);
        Rig r;
        r.port.send("header\n");
        // Poll until `stop_after` h lines are out, then Ctrl-C and a command.
        std::vector<std::string> out;
        for (int i = 0; i < 100 && headerOf(out).lines.size() < size_t(stop_after); ++i) {
            r.proto.poll();
            for (auto& l : r.port.takeLines()) out.push_back(l);
        }
        const bool finished = !out.empty() && starts(out.back(), "ok header");
        r.port.send("\x03id\n");
        for (int i = 0; i < 100 && !(r.port.inputDone() && r.proto.idle()); ++i) r.proto.poll();
        for (auto& l : r.port.takeLines()) out.push_back(l);
        const HeaderReply h = headerOf(out);
        REQUIRE(out.size() >= 2);
        CHECK(starts(out.back(), "ok id "));
        if (stop_after == 11 && finished) continue;  // it had ended: Ctrl-C is just an empty line
        CHECK(h.lines.size() == size_t(stop_after));
        const std::vector<std::string> full = cardHeader(r.target.headerInfo());
        CHECK(std::equal(h.lines.begin(), h.lines.end(), full.begin()));
        CHECK(out[out.size() - 2] == "err aborted header session=1 after " + std::to_string(stop_after) +
                                         " lines (Ctrl-C)");
        CHECK(r.proto.counters().aborted == 1);
    }

    // Ctrl-C right behind the command (CAN this time): not one h line.
    Rig r;
    auto out = r.cmd("header\n\x18status\n");
    REQUIRE(out.size() == 2);
    CHECK(out[0] == "err aborted header session=1 after 0 lines (Ctrl-C)");
    CHECK(starts(out[1], "ok status "));

    // Pipelined commands and garbage before and after (at most the 64 held
    // bytes during a reply): all answered, in order.
    out = r.cmd(std::string("\x80junk\nhdr\nid\nfrob\n") + std::string(40, 'z') +
                "\nheader\nlist\n");
    REQUIRE(out.size() == 1 + 12 + 1 + 1 + 1 + 12 + 1);
    CHECK(starts(out[0], "err garbage line "));
    CHECK(out[12] == "ok header lines=11 rec=1 session=1");
    CHECK(starts(out[13], "ok id "));
    CHECK(out[14] == "err unknown_command \"frob\" (type help)");
    CHECK(out[15] == "err unknown_command \"" + std::string(40, 'z') + "\" (type help)");
    CHECK(out[27] == "ok header lines=11 rec=1 session=1");
    CHECK(out[28] == "ok list files=0");
    const HeaderReply h = headerOf(out);
    std::vector<std::string> twice = cardHeader(r.target.headerInfo());
    const std::vector<std::string> once = twice;
    twice.insert(twice.end(), once.begin(), once.end());
    CHECK(h.lines == twice);
    // More than that during a reply: dropped, one err line after the reply.
    out = r.cmd(std::string("hdr\nid\n") + std::string(200, 'z') + "\nlist\n");
    REQUIRE(out.size() == 12 + 1);
    CHECK(out[11] == "ok header lines=11 rec=1 session=1");
    CHECK(out[12] == "err overflow 209 bytes received during a reply were dropped (64 are held); "
                     "nothing of them ran");
    out = r.cmd("list\n");
    REQUIRE(out.size() == 1);
    CHECK(out[0] == "ok list files=0");

    // A slow port: the same bytes, a few at a time.
    Rig slow;
    slow.port.space_per_call = 5;
    out = slow.cmd("header\nid\n", 100000);
    REQUIRE(out.size() == 13);
    CHECK(headerOf(out).lines == cardHeader(slow.target.headerInfo()));
    CHECK(starts(out[12], "ok id "));
}

TEST_CASE("header: no header yet, or a line the target cannot fit, is a clear err line") {
    Rig r;
    r.target.header_ready = false;
    auto out = r.cmd("header\n");
    REQUIRE(out.size() == 1);
    CHECK(out[0] == "err state no session header yet (recorder not started)");
    r.target.header_ready = true;
    r.target.header_oversize_at = 3;
    out = r.cmd("header\nid\n");
    REQUIRE(out.size() == 5);
    CHECK(starts(out[2], "h #sensor,name=accel,"));
    CHECK(out[3] == "err io header line 3 longer than the line limit");
    CHECK(starts(out[4], "ok id "));
}

TEST_CASE("help lists header") {
    Rig r;
    const auto out = r.cmd("help\n");
    REQUIRE(out.size() == 1);
    CHECK(out[0].find(" | header | ") != std::string::npos);
}

// ---------------------------------------------------------------------------
// Command-line checksums: `LINE*HH`, HH = XOR of the bytes of LINE.

namespace {

// The line with its checksum suffix, computed here from the definition.
std::string summed(const std::string& line, bool lower_hex = false) {
    unsigned x = 0;
    for (unsigned char c : line) x ^= c;
    char hh[3];
    std::snprintf(hh, sizeof(hh), lower_hex ? "%02x" : "%02X", x);
    return line + "*" + hh;
}

// The same line with a checksum that is wrong by `delta` (nonzero).
std::string missummed(const std::string& line, unsigned delta) {
    unsigned x = 0;
    for (unsigned char c : line) x ^= c;
    char hh[3];
    std::snprintf(hh, sizeof(hh), "%02X", (x ^ delta) & 0xFFu);
    return line + "*" + hh;
}

}  // namespace

TEST_CASE("checksum: ok id says cmd_checksum=1 after the other keys") {
    Rig r;
    const auto out = r.cmd("id\n");
    REQUIRE(out.size() == 1);
    CHECK(out[0] ==
          "ok id device=dfr fw=9.8.7 protocol=1 card_format=1 build=test cmd_checksum=1 bget=512 bget_max=16384");
}

TEST_CASE("checksum: a valid suffix (upper or lower case hex) runs the command") {
    Rig r;
    r.target.files["OLD.TXT"] = "x";
    r.target.files["LOG00002.TXT"] = makeFile(300, 11);
    CHECK(summed("id") == "id*0D");  // the example of docs/serial-protocol.md
    auto out = r.cmd("id*0D\n");
    REQUIRE(out.size() == 1);
    CHECK(starts(out[0], "ok id "));
    out = r.cmd("id*0d\r\n");
    REQUIRE(out.size() == 1);
    CHECK(starts(out[0], "ok id "));

    out = r.cmd(summed("stop", true) + "\n");
    REQUIRE(out.size() == 1);
    CHECK(starts(out[0], "ok stop "));
    CHECK_FALSE(r.target.recording);
    out = r.cmd(summed("start") + "\n");
    REQUIRE(out.size() == 1);
    CHECK(starts(out[0], "ok start "));
    CHECK(r.target.recording);
    out = r.cmd(summed("rate 100", true) + "\n");
    REQUIRE(out.size() == 1);
    CHECK(out[0] == "ok rate hz=100 rec=1");
    out = r.cmd(summed("delete old.txt") + "\n");
    REQUIRE(out.size() == 1);
    CHECK(out[0] == "ok delete name=OLD.TXT");
    CHECK(r.target.files.count("OLD.TXT") == 0);

    // A transfer and a list with suffixes give the same reply as without.
    const auto plain = r.cmd("get LOG00002.TXT 10 200\nlist\nstatus\n");
    const auto checked =
        r.cmd(summed("get LOG00002.TXT 10 200") + "\n" + summed("LIST", true) + "\n" + summed("status") + "\n");
    REQUIRE(plain.size() == checked.size());
    CHECK(decodeGet(checked).ok);
    CHECK(decodeGet(checked).data == r.target.files["LOG00002.TXT"].substr(10, 200));
    for (size_t k = 0; k + 1 < plain.size(); ++k) CHECK(plain[k] == checked[k]);
    CHECK(starts(checked.back(), "ok status "));
    CHECK(r.proto.counters().checked == 9);
    CHECK(r.proto.counters().checksum == 0);
    CHECK(r.proto.counters().errors == 0);

    // The suffix is stripped before the words are split: its arguments are checked as before.
    out = r.cmd(summed("rate 9") + "\n" + summed("get A.TXT 1 2 3") + "\n" + summed("frob") + "\n");
    REQUIRE(out.size() == 3);
    CHECK(out[0] == "err bad_argument rate must be an integer from 10 to 400 Hz, got \"9\"");
    CHECK(starts(out[1], "err bad_argument too many arguments"));
    CHECK(out[2] == "err unknown_command \"frob\" (type help)");
}

TEST_CASE("checksum: a wrong suffix is one err line and the command does not run") {
    Rig r;
    r.target.files["LOG00001.TXT"] = "one";
    r.target.files["LOG00003.TXT"] = "three";
    r.target.recording = false;

    auto out = r.cmd("id*0E\n");
    REQUIRE(out.size() == 1);
    CHECK(out[0] == "err checksum line 1: the line says 0E, its bytes give 0D; line ignored");

    const std::string rm = missummed("delete LOG00003.TXT", 0x01);
    out = r.cmd(rm + "\n");
    REQUIRE(out.size() == 1);
    CHECK(starts(out[0], "err checksum line 2: the line says "));
    CHECK(r.target.files.count("LOG00003.TXT") == 1);
    CHECK(r.target.deletes == 0);

    out = r.cmd(missummed("start", 0x80) + "\n");
    REQUIRE(out.size() == 1);
    CHECK(starts(out[0], "err checksum line 3: "));
    CHECK_FALSE(r.target.recording);
    CHECK(r.target.starts == 0);

    out = r.cmd(missummed("rate 200", 0x10) + "\n" + missummed("stream on", 0x42) + "\n" +
                missummed("get LOG00001.TXT", 0xFF) + "\n" + missummed("header", 0x08) + "\n" +
                missummed("list", 0x04) + "\n");
    REQUIRE(out.size() == 5);
    for (const auto& l : out) CHECK(starts(l, "err checksum line "));
    CHECK(r.target.rate == 40);
    CHECK(r.target.rate_sets == 0);
    CHECK(r.target.header_begins == 0);
    CHECK(r.proto.idle());

    // The message quotes both values; lower-case digits are read as hex.
    out = r.cmd("stop*ab\n");  // 's'^'t'^'o'^'p' = 0x73^0x74^0x6F^0x70 = 0x18
    REQUIRE(out.size() == 1);
    CHECK(out[0] == "err checksum line 9: the line says AB, its bytes give 18; line ignored");

    // Counted: checksum errors are err lines, so status rx_errors includes them.
    CHECK(r.proto.counters().checksum == 9);
    out = r.cmd("status\n");
    REQUIRE(out.size() == 1);
    CHECK(key(out[0], "rx_errors") == "9");
    CHECK(key(out[0], "rx_lines") == "10");
    CHECK(key(out[0], "stream") == "0");

    // Lines without a suffix work as before, and after a bad one the next good one runs.
    out = r.cmd("delete LOG00003.TXT\n" + summed("start") + "\n");
    REQUIRE(out.size() == 2);
    CHECK(out[0] == "ok delete name=LOG00003.TXT");
    CHECK(starts(out[1], "ok start "));
    CHECK(r.target.recording);
}

TEST_CASE("checksum: '*' with one digit, non-hex digits or trailing text is no suffix (as before)") {
    Rig r;
    r.target.files["A.TXT"] = "hello";
    const char* cases[][2] = {
        {"help*1", "err unknown_command \"help*1\" (type help)"},
        {"id*", "err unknown_command \"id*\" (type help)"},
        {"id*0G", "err unknown_command \"id*0G\" (type help)"},
        {"id*0D ", "err unknown_command \"id*0D\" (type help)"},
        {"id* 0D", "err unknown_command \"id*\" (type help)"},
        {"rm A.TXT*", "err bad_argument not an 8.3 file name: \"A.TXT*\""},
        {"rm A.TXT*4", "err bad_argument not an 8.3 file name: \"A.TXT*4\""},
        {"rate 100*xy", "err bad_argument rate must be an integer from 10 to 400 Hz, got \"100*xy\""},
    };
    for (const auto& c : cases) {
        CAPTURE(c[0]);
        const auto out = r.cmd(std::string(c[0]) + "\n");
        REQUIRE(out.size() == 1);
        CHECK(out[0] == c[1]);
    }
    CHECK(r.target.files.count("A.TXT") == 1);
    CHECK(r.target.rate == 40);
    CHECK(r.proto.counters().checksum == 0);
    CHECK(r.proto.counters().checked == 0);
    // A space before the suffix belongs to the line: "id *0D" is "id " with a wrong
    // checksum ('i' ^ 'd' ^ ' ' = 0x2D), and with the right one it is id.
    auto out = r.cmd("id *0D\n");
    REQUIRE(out.size() == 1);
    CHECK(out[0] == "err checksum line 9: the line says 0D, its bytes give 2D; line ignored");
    out = r.cmd(summed("id ") + "\n");
    REQUIRE(out.size() == 1);
    CHECK(starts(out[0], "ok id "));
}

namespace {

// What the recorder does with one input: its reply and the state it leaves.
struct Outcome {
    std::vector<std::string> reply;
    std::string state;
};

Outcome runOnFreshRig(const std::string& input, bool recording) {
    Rig r;
    r.target.recording = recording;
    r.target.files["LOG00001.TXT"] = makeFile(5000, 21);
    r.target.files["LOG00002.TXT"] = makeFile(9000, 22);
    r.target.files["LOG00003.TXT"] = makeFile(700, 23);
    Outcome o;
    o.reply = r.cmd(input);
    // The state: files, recording, rate, session, calls made, stream setting.
    std::ostringstream st;
    for (const auto& f : r.target.files) st << f.first << ':' << f.second.size() << ' ';
    st << "rec=" << r.target.recording << " rate=" << r.target.rate << " session=" << r.target.session
       << " starts=" << r.target.starts << " stops=" << r.target.stops
       << " deletes=" << r.target.deletes << " rate_sets=" << r.target.rate_sets
       << " header_begins=" << r.target.header_begins;
    const auto status = r.cmd("status\n");
    REQUIRE(status.size() == 1);
    st << " stream=" << key(status[0], "stream");
    o.state = st.str();
    return o;
}

bool allErr(const std::vector<std::string>& lines) {
    for (const auto& l : lines) {
        if (!starts(l, "err ")) return false;
    }
    return true;
}

}  // namespace

TEST_CASE("checksum: every single bit flip and every dropped byte of a suffixed line is caught") {
    // The lines a host sends, each from the state it would send it in.
    const std::pair<const char*, bool> lines[] = {
        {"id", true},
        {"status", true},
        {"list", true},
        {"header", true},
        {"start", false},
        {"stop", true},
        {"rate 100", true},
        {"stream 5", true},
        {"stream off", true},
        {"get LOG00001.TXT", true},
        {"get LOG00001.TXT 0", true},
        {"get LOG00002.TXT 4096 1000", true},
        {"bget LOG00001.TXT 0", true},
        {"bget LOG00002.TXT 4096 1000", true},
        {"delete LOG00001.TXT", true},
        {"rm LOG00003.TXT", false},
    };
    const Outcome nothing = runOnFreshRig("", true);
    const Outcome nothing_stopped = runOnFreshRig("", false);
    int variants = 0, refused = 0, intended = 0, split = 0, star_dropped = 0;
    for (const auto& [text, recording] : lines) {
        const std::string good = summed(text) + "\n";
        const Outcome want = runOnFreshRig(good, recording);
        REQUIRE(!want.reply.empty());
        REQUIRE(!starts(want.reply.back(), "err "));
        const std::string& unchanged = recording ? nothing.state : nothing_stopped.state;
        const std::string t(text);
        const bool read_only = t == "id" || t == "status" || t == "list" || t == "header" ||
                               t == "stream off" || starts(t, "get ") || starts(t, "bget ");
        CHECK(read_only == (want.state == unchanged || t == "header"));
        const size_t star = good.size() - 4;  // position of '*'
        // Damaged copies; the next line end (from the next command) follows them.
        std::vector<std::pair<std::string, std::string>> damaged;  // input, description
        for (size_t pos = 0; pos < good.size(); ++pos) {
            for (int bit = 0; bit < 8; ++bit) {
                std::string d = good;
                d[pos] = static_cast<char>(d[pos] ^ (1 << bit));
                damaged.emplace_back(d + "\n", "flip byte " + std::to_string(pos) + " bit " +
                                                   std::to_string(bit));
            }
            std::string d = good;
            d.erase(pos, 1);
            damaged.emplace_back(d + "\n", "drop byte " + std::to_string(pos));
        }
        for (const auto& [input, what] : damaged) {
            CAPTURE(text);
            CAPTURE(what);
            ++variants;
            const Outcome got = runOnFreshRig(input, recording);
            const bool at_star = what == "drop byte " + std::to_string(star) ||
                                 starts(what, "flip byte " + std::to_string(star) + " ");
            if (allErr(got.reply) && got.state == unchanged) {
                ++refused;  // nothing ran (an err line, or silence: the host times out and resends)
            } else if (got.reply == want.reply && got.state == want.state) {
                ++intended;  // the damage fell on the line end: the intended line, intact
            } else if (at_star && got.state == want.state &&
                       std::equal(want.reply.begin(), want.reply.end(), got.reply.begin()) &&
                       allErr(std::vector<std::string>(got.reply.begin() + want.reply.size(),
                                                       got.reply.end()))) {
                // '*' became a line end: the intact body ran, "HH" was refused.
                ++split;
                CHECK(got.reply.size() == want.reply.size() + 1);
            } else if (at_star && starts(what, "drop") && !got.reply.empty() &&
                       got.reply.front() != want.reply.front()) {
                // Without its '*' the digits joined the last word: a number grew
                // (get OFFSET/LENGTH, stream N). Never a delete or a state change
                // other than the stream setting; the reply's first line differs
                // from the intended one in the field the host checks.
                ++star_dropped;
                CHECK((starts(text, "get ") || starts(text, "bget ") || starts(text, "stream ")));
                CHECK(got.state.substr(0, got.state.find(" stream=")) ==
                      want.state.substr(0, want.state.find(" stream=")));
            } else {
                FAIL_CHECK("damage not caught; reply: " << (got.reply.empty() ? "" : got.reply[0])
                                                        << " state: " << got.state);
            }
        }
    }
    MESSAGE("variants " << variants << ": refused " << refused << ", intended " << intended
                        << ", '*' became a line end " << split << ", '*' dropped into a number "
                        << star_dropped);
    CHECK(refused > 0.9 * variants);
}

TEST_CASE("checksum: Ctrl-C and CAN still stop get, list and header; suffixed input is held") {
    Rig r;
    r.target.files["LOG00007.TXT"] = makeFile(20000, 31);
    r.port.send(summed("get LOG00007.TXT") + "\n");
    for (int i = 0; i < 4; ++i) r.proto.poll();
    r.port.send(summed("id") + "\n" + missummed("status", 1) + "\n\x03" + summed("list") + "\n");
    auto out = r.cmd("");
    const GetResult g = decodeGet(out);
    CHECK_FALSE(g.ok);
    CHECK(g.data.size() < 20000);
    REQUIRE(out.size() >= 5);
    CHECK(out[out.size() - 5] == "err aborted get LOG00007.TXT stopped at offset " +
                                     std::to_string(g.data.size()) + " (Ctrl-C)");
    CHECK(starts(out[out.size() - 4], "ok id "));  // held lines run after it, in order
    CHECK(starts(out[out.size() - 3], "err checksum line "));
    CHECK(out[out.size() - 2] == "file LOG00007.TXT 20000");
    CHECK(out.back() == "ok list files=1");

    out = r.cmd(summed("header") + "\n\x18" + summed("status") + "\n");
    REQUIRE(out.size() == 2);
    CHECK(out[0] == "err aborted header session=1 after 0 lines (Ctrl-C)");
    CHECK(starts(out[1], "ok status "));
    out = r.cmd(summed("list") + "\n\x03");
    REQUIRE(out.size() == 1);
    CHECK(out[0] == "err aborted list (Ctrl-C)");
    CHECK(r.proto.counters().aborted == 3);
}
