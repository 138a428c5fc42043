// The native recorder: CSV replay through the emulated chips and the real
// drivers into a directory card; the card parses back to the input within
// one LSB; sensor faults, card stalls and power cuts; the serial protocol
// against the real recorder while it records.
#include <doctest.h>

#include "../support/ref_crc32.h"
#include "../support/ref_line_checksum.h"

#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "../../../firmware/native/csv_replay.h"
#include "../../../firmware/native/generator.h"
#include "../../../firmware/native/options.h"
#include "../../../firmware/native/recorder_app.h"
#include "card_reader.h"
#include "protocol.h"
#include "protocol_recorder.h"

using namespace dfr;
using namespace dfr::native;

namespace {

std::string tempDir() {
    char tmpl[] = "/tmp/dfr_native_XXXXXX";
    const char* d = ::mkdtemp(tmpl);
    REQUIRE(d != nullptr);
    return d;
}

const char* kHeader =
    "t_us,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyro_x_rad_s,gyro_y_rad_s,gyro_z_rad_s,mag_x_T,mag_y_T,"
    "mag_z_T,fault\n";

struct Row {
    uint64_t t_us;
    double v[9];
    std::string fault;
};

void writeCsv(const std::string& path, const std::vector<Row>& rows) {
    FILE* f = std::fopen(path.c_str(), "w");
    REQUIRE(f != nullptr);
    std::fputs(kHeader, f);
    for (const auto& r : rows) {
        std::fprintf(f, "%llu", (unsigned long long)r.t_us);
        for (double x : r.v) std::fprintf(f, ",%.17g", x);
        std::fprintf(f, ",%s\n", r.fault.c_str());
    }
    std::fclose(f);
}

// Runs a replay; returns the summary line.
std::string replay(Options o) {
    FILE* s = std::tmpfile();
    REQUIRE(s != nullptr);
    const int rc = runReplay(o, s);
    REQUIRE(rc == 0);
    std::rewind(s);
    char buf[2048] = {};
    const size_t n = std::fread(buf, 1, sizeof(buf) - 1, s);
    std::fclose(s);
    return std::string(buf, n);
}

long summaryValue(const std::string& summary, const std::string& key) {
    const size_t p = summary.find(" " + key + "=");
    REQUIRE(p != std::string::npos);
    return std::strtol(summary.c_str() + p + key.size() + 2, nullptr, 10);
}

std::vector<Row> steadyRows(int n, uint64_t period_us, uint64_t t0 = 1000) {
    std::vector<Row> rows;
    for (int i = 0; i < n; ++i) {
        Row r{t0 + period_us * uint64_t(i), {0.5, -0.25, 9.80665, 0.01, -0.02, 3.0 * std::sin(i * 0.1),
                                            2e-5, -1e-5, -4e-5},
              ""};
        rows.push_back(r);
    }
    return rows;
}

Options optionsFor(const std::string& dir, const std::string& csv) {
    Options o;
    o.out_dir = dir;
    o.csv = csv;
    o.file_bytes = 1u << 20;
    return o;
}

}  // namespace

TEST_CASE("replay: the card parses back to the input values within one LSB, clipping exact") {
    const std::string dir = tempDir();
    std::mt19937 rng(2024);
    std::uniform_real_distribution<double> acc(-200.0, 200.0);    // beyond +-16 g sometimes
    std::uniform_real_distribution<double> gyro(-45.0, 45.0);     // beyond 2000 dps sometimes
    std::uniform_real_distribution<double> mag(-2.2e-4, 2.2e-4);  // beyond the 12-bit range sometimes
    std::vector<Row> rows;
    for (int i = 0; i < 2000; ++i) {
        Row r{5000 + 25000ull * uint64_t(i) + uint64_t(rng() % 900), {}, ""};
        for (int k = 0; k < 3; ++k) r.v[k] = acc(rng);
        for (int k = 3; k < 6; ++k) r.v[k] = gyro(rng);
        for (int k = 6; k < 9; ++k) r.v[k] = mag(rng);
        rows.push_back(r);
    }
    writeCsv(dir + "/in.csv", rows);
    const std::string summary = replay(optionsFor(dir + "/card", dir + "/in.csv"));
    CHECK(summaryValue(summary, "samples") == 2000);
    CHECK(summaryValue(summary, "lost_overflow") == 0);

    const Card card = parseCard(readFile(dir + "/card/LOG00001.TXT"));
    CHECK(card.bad_checksums == 0);
    CHECK(card.tail_all_blank);
    REQUIRE(card.sessions.size() == 1);
    const CardSession& s = card.sessions[0];
    REQUIRE(s.columns.size() == 11);
    REQUIRE(s.samples.size() == rows.size());
    const auto& sc = s.header.at("#scale");
    const auto& rg = s.header.at("#range");
    const char* cols[9] = {"ax", "ay", "az", "gx", "gy", "gz", "mx", "my", "mz"};
    // The sensor's own axis order: the magnetometer's registers are X, Z, Y,
    // the card writes X, Y, Z (columns named mx, my, mz).
    int clipped = 0;
    for (size_t i = 0; i < rows.size(); ++i) {
        const auto& line = s.samples[i];
        REQUIRE(line.size() == 11);
        CHECK(line[0] == int64_t(i));
        CHECK(line[1] == int64_t(rows[i].t_us));
        for (int k = 0; k < 9; ++k) {
            const double scale = std::strtod(sc.at(cols[k]).c_str(), nullptr);
            const std::string r = rg.at(cols[k]);
            const long lo = std::strtol(r.c_str(), nullptr, 10);
            const long hi = std::strtol(r.c_str() + r.find(':') + 1, nullptr, 10);
            const int64_t raw = line[2 + k];
            const double want = rows[i].v[k];
            if (raw == lo || raw == hi) {
                ++clipped;
                CHECK(want * (raw == lo ? -1 : 1) >= (std::fabs(double(raw)) - 0.5) * scale * (1 - 1e-6));
            } else {
                INFO("row ", i, " column ", cols[k]);
                CHECK(std::fabs(double(raw) * scale - want) <= scale);
            }
        }
    }
    CHECK(clipped > 100);  // the ranges above make every channel clip now and then
    CHECK(s.events.back().rfind("!stop,reason=command,samples=2000", 0) == 0);
}

TEST_CASE("replay: a NACKing chip drops exactly that sample, with !lost reason=sensor") {
    const std::string dir = tempDir();
    auto rows = steadyRows(100, 25000);
    rows[10].fault = "nack_gyro";
    rows[20].fault = "nack_accel";
    rows[30].fault = "nack_mag";
    writeCsv(dir + "/in.csv", rows);
    const std::string summary = replay(optionsFor(dir + "/card", dir + "/in.csv"));
    CHECK(summaryValue(summary, "lost_sensor") == 3);
    const Card card = parseCard(readFile(dir + "/card/LOG00001.TXT"));
    REQUIRE(card.sessions.size() == 1);
    const CardSession& s = card.sessions[0];
    CHECK(s.samples.size() == 97);
    std::vector<int64_t> seqs;
    for (const auto& r : s.samples) seqs.push_back(r[0]);
    for (int64_t gap : {10, 20, 30}) {
        CHECK(std::find(seqs.begin(), seqs.end(), gap) == seqs.end());
        bool found = false;
        for (const auto& e : s.events) {
            found |= e == "!lost,count=1,from_seq=" + std::to_string(gap) + ",reason=sensor";
        }
        CHECK(found);
    }
}

TEST_CASE("replay: hang_bus rows cost Wire's timeout, the rows inside it are missed ticks, all accounted") {
    const std::string dir = tempDir();
    Options o = optionsFor(dir + "/card", dir + "/in.csv");
    o.rate_hz = 400;
    auto rows = steadyRows(2000, 2500);
    for (int i = 400; i < 440; ++i) rows[size_t(i)].fault = "hang_bus";   // 0.1 s
    writeCsv(dir + "/in.csv", rows);
    const std::string summary = replay(o);
    const Card card = parseCard(readFile(dir + "/card/LOG00001.TXT"));
    REQUIRE(card.sessions.size() == 1);
    const CardSession& s = card.sessions[0];
    uint64_t lost = 0;
    int faults = 0, recovered = 0;
    for (const auto& e : s.events) {
        const size_t p = e.find("count=");
        if (e.rfind("!lost,", 0) == 0 && p != std::string::npos) lost += std::strtoull(e.c_str() + p + 6, nullptr, 10);
        faults += e == "!fault,sensor=i2c,status=bus_error";
        recovered += e == "!recovered,sensor=i2c";
    }
    CHECK(faults == 1);
    CHECK(recovered == 1);
    // Every tick of the 2000 rows is a sample or lost, once.
    CHECK(s.samples.size() + lost == 2000);
    CHECK(lost >= 40);
    CHECK(lost <= 40 + 64);
    CHECK(summaryValue(summary, "lost_sensor") == long(lost));
}

TEST_CASE("replay: card_busy rows for 8 s, --erase-fail and --reset-reason watchdog") {
    const std::string dir = tempDir();
    Options o = optionsFor(dir + "/card", dir + "/in.csv");
    o.erase_fail = 1;
    o.watchdog_reset = true;
    auto rows = steadyRows(800, 25000);                                    // 20 s at 40 Hz
    for (int i = 120; i < 440; ++i) rows[size_t(i)].fault = "card_busy";   // 3 s .. 11 s
    writeCsv(dir + "/in.csv", rows);
    replay(o);
    const Card a = parseCard(readFile(dir + "/card/LOG00001.TXT"));
    const Card b = parseCard(readFile(dir + "/card/LOG00002.TXT"));
    REQUIRE(a.sessions.size() == 1);
    REQUIRE(b.sessions.size() == 1);
    const auto has = [](const CardSession& s, const std::string& ev) {
        return std::find(s.events.begin(), s.events.end(), ev) != s.events.end();
    };
    CHECK(has(a.sessions[0], "!reset,reason=watchdog"));
    CHECK(has(a.sessions[0], "!fault,sensor=card,status=write_error"));   // the failed first erase
    CHECK(has(b.sessions[0], "!fault,sensor=card,status=busy"));
    CHECK(has(b.sessions[0], "!recovered,sensor=card"));
    CHECK_FALSE(has(b.sessions[0], "!reset,reason=watchdog"));
}

TEST_CASE("replay --no-mag: six raw columns and the magnetometer reported absent") {
    const std::string dir = tempDir();
    writeCsv(dir + "/in.csv", steadyRows(50, 25000));
    Options o = optionsFor(dir + "/card", dir + "/in.csv");
    o.no_mag = true;
    replay(o);
    const Card card = parseCard(readFile(dir + "/card/LOG00001.TXT"));
    REQUIRE(card.sessions.size() == 1);
    const auto& cols = card.sessions[0].columns;
    CHECK(cols == std::vector<std::string>{"seq", "t_us", "ax", "ay", "az", "gx", "gy", "gz"});
    CHECK(card.sessions[0].samples.size() == 50);
    CHECK(card.sessions[0].samples[0].size() == 8);
}

TEST_CASE("replay --mount: the header carries the mapping and offsets") {
    const std::string dir = tempDir();
    writeCsv(dir + "/in.csv", steadyRows(5, 25000));
    Options o;
    std::string err;
    const char* argv[] = {"nr", "--csv", "x", "--mount", "x=-y,y=+x,z=-z,offset_x_m=0.05"};
    REQUIRE(parseOptions(5, const_cast<char**>(argv), o, err) == 0);
    o.csv = dir + "/in.csv";
    o.out_dir = dir + "/card";
    o.file_bytes = 1u << 20;
    replay(o);
    const Card card = parseCard(readFile(dir + "/card/LOG00001.TXT"));
    REQUIRE(card.sessions.size() == 1);
    const auto& m = card.sessions[0].header.at("#mount");
    CHECK(m.at("x") == "-y");
    CHECK(m.at("y") == "+x");
    CHECK(m.at("z") == "-z");
    CHECK(std::fabs(std::strtod(m.at("offset_x_m").c_str(), nullptr) - 0.05) < 1e-9);
}

TEST_CASE("replay at 400 Hz with 500 ms card stalls every 2 s: nothing lost, no write while busy") {
    const std::string dir = tempDir();
    writeCsv(dir + "/in.csv", steadyRows(400 * 20, 2500));
    Options o = optionsFor(dir + "/card", dir + "/in.csv");
    o.rate_hz = 400;
    o.stall_ms = 500;
    o.stall_every_s = 2.0;
    const std::string summary = replay(o);
    CHECK(summaryValue(summary, "stalls") >= 9);
    CHECK(summaryValue(summary, "writes_while_busy") == 0);
    CHECK(summaryValue(summary, "lost_overflow") == 0);
    CHECK(summaryValue(summary, "lost_card") == 0);
    CHECK(summaryValue(summary, "ring_high_water") > 150);  // the stalls really filled the ring
    const Card card = parseCard(readFile(dir + "/card/LOG00001.TXT"));
    REQUIRE(card.sessions.size() == 1);
    CHECK(card.sessions[0].samples.size() == 8000);
}

TEST_CASE("replay --power-cut-at-us: the card holds sound lines up to at most 1 s before the cut") {
    const std::string dir = tempDir();
    const auto rows = steadyRows(400, 25000);  // 10 s
    writeCsv(dir + "/in.csv", rows);
    Options o = optionsFor(dir + "/card", dir + "/in.csv");
    o.power_cut = true;
    o.power_cut_at_us = 7500000;
    replay(o);
    const Card card = parseCard(readFile(dir + "/card/LOG00001.TXT"));
    CHECK(card.bad_checksums == 0);  // every complete line is sound (a cut last line may be partial)
    CHECK(card.tail_all_blank);
    REQUIRE(card.sessions.size() == 1);
    const CardSession& s = card.sessions[0];
    REQUIRE(!s.samples.empty());
    const int64_t last_t = s.samples.back()[1];
    CHECK(last_t <= 7500000);
    CHECK(last_t >= 7500000 - 1000000);
    for (const auto& e : s.events) CHECK(e.rfind("!stop", 0) != 0);  // no clean end
    for (size_t i = 0; i < s.samples.size(); ++i) CHECK(s.samples[i][0] == int64_t(i));
}

TEST_CASE("replay --trim: the blank tail is cut, the lines are unchanged") {
    const std::string dir = tempDir();
    writeCsv(dir + "/in.csv", steadyRows(300, 25000));
    Options o = optionsFor(dir + "/a", dir + "/in.csv");
    replay(o);
    o.out_dir = dir + "/b";
    o.trim = true;
    replay(o);
    const std::string full = readFile(dir + "/a/LOG00001.TXT");
    const std::string trimmed = readFile(dir + "/b/LOG00001.TXT");
    CHECK(full.size() == (1u << 20));
    REQUIRE(trimmed.size() < full.size());
    CHECK(trimmed.back() == '\n');
    CHECK(full.compare(0, trimmed.size(), trimmed) == 0);
    CHECK(full.find_first_not_of('\0', trimmed.size()) == std::string::npos);
}

TEST_CASE("CSV input errors name the file, the line and the problem") {
    const std::string dir = tempDir();
    const std::string good = "1000,0,0,9.8,0,0,0,0,0,0,\n";
    const char* cases[][2] = {
        {"t,ax\n1,2\n", "in.csv:1: bad header"},
        {"", "in.csv: empty file"},
        {"HDR1000,0,0,9.8,0,0,0,0,0,0\n", "in.csv:2: expected 11 fields, got 10"},
        {"HDR1000,0,0,9.8,0,0,0,0,0,0,,7\n", "in.csv:2: expected 11 fields, got more"},
        {"HDR-5,0,0,9.8,0,0,0,0,0,0,\n", "in.csv:2: t_us must be a non-negative integer"},
        {"HDR1000,0,zero,9.8,0,0,0,0,0,0,\n", "in.csv:2: acc_y_mps2 is not a finite number: \"zero\""},
        {"HDR1000,0,0,nan,0,0,0,0,0,0,\n", "in.csv:2: acc_z_mps2 is not a finite number"},
        {"HDR1000,0,0,9.8,0,0,0,0,0,,\n", "in.csv:2: mag_z_T is not a finite number: \"\""},
        {"HDR1000,0,0,9.8,0,0,0,0,0,0,nack_all\n", "in.csv:2: fault must be empty, nack_gyro"},
        {"HDR\n1000,0,0,9.8,0,0,0,0,0,0,\n1000,0,0,9.8,0,0,0,0,0,0,\n",
         "in.csv:4: t_us 1000 is not after the previous row's 1000"},
    };
    for (const auto& c : cases) {
        std::string text = c[0];
        if (text.rfind("HDR", 0) == 0) text = std::string(kHeader) + text.substr(3);
        const std::string path = dir + "/in.csv";
        FILE* f = std::fopen(path.c_str(), "w");
        std::fputs(text.c_str(), f);
        std::fclose(f);
        CsvReplay csv;
        std::string err;
        bool failed = !csv.open(path, err);
        ReplayRow row;
        while (!failed) {
            const auto n = csv.next(row, err);
            if (n == CsvReplay::Next::Error) failed = true;
            if (n == CsvReplay::Next::End) break;
        }
        CAPTURE(c[0]);
        CHECK(failed);
        CHECK(err.find(c[1]) != std::string::npos);
        if (err.find(c[1]) == std::string::npos) MESSAGE(err);
    }
    // A header without the fault column is fine; so is CRLF.
    FILE* f = std::fopen((dir + "/ok.csv").c_str(), "w");
    std::string hdr(kHeader);
    hdr = hdr.substr(0, hdr.size() - 7) + "\r\n";
    std::fputs((hdr + "1,0,0,9.8,0,0,0,0,0,0\r\n2,0,0,9.8,0,0,0,0,0,0\r\n").c_str(), f);
    std::fclose(f);
    CsvReplay csv;
    std::string err;
    REQUIRE(csv.open(dir + "/ok.csv", err));
    ReplayRow row;
    CHECK(csv.next(row, err) == CsvReplay::Next::Row);
    CHECK(csv.next(row, err) == CsvReplay::Next::Row);
    CHECK(row.t_us == 2);
    CHECK(csv.next(row, err) == CsvReplay::Next::End);
}

TEST_CASE("options: bad values are usage errors with a message") {
    const char* bad[][3] = {
        {"--rate", "9", "--rate must be an integer from 10 to 400"},
        {"--rate", "abc", "--rate must be"},
        {"--mount", "x=+x,y=+x,z=+z", "three different sensor axes"},
        {"--mount", "x=up", "bad value \"up\" for x"},
        {"--mount", "w=+x", "unknown key \"w\""},
        {"--stall-ms", "-1", "--stall-ms must be"},
        {"--gyro-id", "0x00", "--gyro-id must be 0xD7"},
        {"--time-scale", "0", "--time-scale must be"},
        {"--bogus", "1", "unknown option \"--bogus\""},
    };
    for (const auto& b : bad) {
        Options o;
        std::string err;
        const char* argv[] = {"nr", "--csv", "x.csv", b[0], b[1]};
        CAPTURE(b[0]);
        CHECK(parseOptions(5, const_cast<char**>(argv), o, err) == 2);
        CHECK(err.find(b[2]) != std::string::npos);
    }
    Options o;
    std::string err;
    const char* argv[] = {"nr", "--stall-ms", "500"};
    CHECK(parseOptions(3, const_cast<char**>(argv), o, err) == 2);  // and no --stall-every-s, no csv
}

namespace {

// The protocol's byte stream for in-process tests.
struct StringPort : SerialPort {
    std::string in, out;
    size_t pos = 0;
    int readByte() override { return pos < in.size() ? static_cast<uint8_t>(in[pos++]) : -1; }
    size_t writeSpace() override { return 4096; }
    size_t writeBytes(const uint8_t* p, size_t n) override {
        out.append(reinterpret_cast<const char*>(p), n);
        return n;
    }
};

// Bytes of all data lines in `text` from `from` on, each chunk's CRC checked.
std::string dataOf(const std::string& text, int* bad_crc) {
    std::string data;
    std::istringstream is(text);
    for (std::string l; std::getline(is, l);) {
        if (l.rfind("data ", 0) != 0) continue;
        std::istringstream ls(l);
        std::string tag, off, crc, hex;
        ls >> tag >> off >> crc >> hex;
        std::string bytes;
        for (size_t k = 0; k + 1 < hex.size(); k += 2) {
            bytes += char(std::strtoul(hex.substr(k, 2).c_str(), nullptr, 16));
        }
        if (std::strtoul(crc.c_str(), nullptr, 16) != refCrc32(bytes)) ++*bad_crc;
        data += bytes;
    }
    return data;
}

// The real recorder on a directory card, begun, with the protocol on a
// StringPort: what every protocol case below starts from. `opts` gives all
// but the card (`dir`, 1 MiB files).
struct ProtoRig {
    Options o;
    RecorderConfig cfg;
    Rig rig;
    Status began;  // what rig.rec.begin() returned
    RecorderTarget target;
    StringPort port;
    Protocol proto;
    uint64_t t = 0;                    // the last tick's time
    std::optional<double> spin_rad_s;  // set: each tick loads generateSpin(t, *spin_rad_s) first

    explicit ProtoRig(const std::string& dir, Options opts = Options())
        : o(onCard(opts, dir)),
          cfg(configFor(o)),
          rig(o, cfg),
          began(rig.rec.begin()),
          target(rig.rec, rig.card, "test"),
          proto(target, port) {}

    // One sampler tick, one period after the last.
    void tick() {
        t += rig.rec.period_us();
        if (spin_rad_s) {
            const Generated g = generateSpin(t, *spin_rad_s);
            rig.load(g.acc_mps2, g.gyro_rad_s, g.mag_T);
        }
        rig.tickAt(t, RowFault::None);
    }
    // `ticks` ticks, each followed by one recorder poll and one protocol poll.
    void run(int ticks) {
        for (int i = 0; i < ticks; ++i) {
            tick();
            rig.rec.poll();
            proto.poll();
        }
    }
    // Protocol polls until the port's input is read and the reply has ended
    // (at most `max_polls`).
    void drain(int max_polls) {
        for (int k = 0; k < max_polls && (port.pos < port.in.size() || !proto.idle()); ++k) proto.poll();
    }
    void finish() { rig.finish(t, cfg, 0); }

   private:
    static Options onCard(Options opts, const std::string& dir) {
        opts.out_dir = dir;
        opts.file_bytes = 1u << 20;
        return opts;
    }
};

}  // namespace

TEST_CASE("protocol on the real recorder: garbage and transfers while recording lose nothing") {
    const std::string dir = tempDir();
    Options o;
    o.rate_hz = 100;
    ProtoRig r(dir, o);
    REQUIRE(r.began == Status::Ok);

    std::mt19937 rng(5);
    const double acc[3] = {0, 0, 9.80665}, gyro[3] = {0.1, 0.2, 30}, mag[3] = {2e-5, 0, -4e-5};
    r.rig.load(acc, gyro, mag);
    const int kTicks = 3000;  // 30 s at 100 Hz
    for (int i = 0; i < kTicks; ++i) {
        r.tick();
        r.rig.rec.poll();
        // Every 100 ms something arrives on the serial line.
        if (i % 10 == 5) {
            switch ((i / 10) % 6) {
                case 0: {
                    std::string g;
                    for (int k = 0; k < 300; ++k) g += char(rng());
                    r.port.in += g + "\n";
                    break;
                }
                case 1: r.port.in += "status\n"; break;
                case 2: r.port.in += "get LOG00001.TXT 0 3000\n"; break;
                case 3: r.port.in += std::string(1000, 'A') + "\n"; break;
                case 4: r.port.in += "rate 5\nget\ndelete LOG00001.TXT\nstart\nwhat\n"; break;
                case 5: r.port.in += "list\n"; break;
            }
        }
        for (int k = 0; k < 8; ++k) r.proto.poll();
    }
    // The recorder kept sampling through all of it.
    const RecorderStatus st = r.rig.rec.status();
    CHECK(st.recording);
    CHECK(st.seq == uint32_t(kTicks));
    CHECK(st.health.samples_queued == uint32_t(kTicks));
    CHECK(st.health.lost_overflow == 0);
    CHECK(st.health.lost_card == 0);
    CHECK(st.health.lost_sensor == 0);
    CHECK(st.rate_hz == 100);
    CHECK(r.proto.counters().garbage + r.proto.counters().too_long >= 90);
    CHECK(r.port.out.find("err busy in use by the recorder: \"LOG00001.TXT\"") != std::string::npos);
    CHECK(r.port.out.find("err state already recording") != std::string::npos);
    CHECK(r.port.out.find("err bad_argument rate must be an integer from 10 to 400 Hz") != std::string::npos);

    // Now pull the file through the protocol, in two parts (resume).
    r.finish();
    const std::string disk = readFile(dir + "/LOG00001.TXT");
    r.port.out.clear();
    r.port.in += "get LOG00001.TXT 0 100000\n";
    r.drain(5000);
    const std::string first_out = r.port.out;
    r.port.out.clear();
    r.port.in += "get LOG00001.TXT 100000 50000\n";
    r.drain(5000);
    int bad = 0;
    const std::string a = dataOf(first_out, &bad), b = dataOf(r.port.out, &bad);
    CHECK(bad == 0);
    CHECK(a.size() == 100000);
    CHECK(b.size() == 50000);
    CHECK(a + b == disk.substr(0, 150000));
    CHECK(first_out.find("ok get name=LOG00001.TXT offset=0 length=100000 crc=") != std::string::npos);

    // Every tick is on the card: seq 0..kTicks-1, no gaps.
    const Card card = parseCard(disk);
    REQUIRE(card.sessions.size() == 1);
    REQUIRE(card.sessions[0].samples.size() == size_t(kTicks));
    for (int i = 0; i < kTicks; ++i) CHECK(card.sessions[0].samples[size_t(i)][0] == i);
}

TEST_CASE("protocol on the real recorder: stop, rate and start make new sessions; stream") {
    const std::string dir = tempDir();
    ProtoRig r(dir);
    REQUIRE(r.began == Status::Ok);
    r.spin_rad_s = 2.0;
    r.run(40);
    r.port.in += "stop\n";
    r.run(20);
    r.port.in += "rate 100\nstart\n";
    r.run(50);
    r.port.in += "rate 200\n";
    r.run(50);
    r.port.in += "stream on\n";
    r.run(10);
    r.port.in += "stream off\n";
    r.run(5);
    r.finish();
    CHECK(r.port.out.find("ok stop session=1") != std::string::npos);
    CHECK(r.port.out.find("ok rate hz=100 rec=0") != std::string::npos);  // set while stopped
    CHECK(r.port.out.find("ok start") != std::string::npos);
    size_t stream_lines = 0;
    for (size_t p = r.port.out.find("\ns "); p != std::string::npos; p = r.port.out.find("\ns ", p + 1)) {
        ++stream_lines;
    }
    CHECK(stream_lines >= 5);
    CHECK(stream_lines <= 10);
    const Card card = parseCard(readFile(dir + "/LOG00001.TXT"));
    REQUIRE(card.sessions.size() == 3);
    CHECK(card.sessions[0].header.at("#rate").at("nominal_hz") == "40");
    CHECK(card.sessions[1].header.at("#rate").at("nominal_hz") == "100");
    CHECK(card.sessions[2].header.at("#rate").at("nominal_hz") == "200");
    CHECK(card.sessions[0].events.back().rfind("!stop,reason=command", 0) == 0);
    CHECK(card.sessions[1].events.back().rfind("!stop,reason=rate", 0) == 0);
}

namespace {

// The header lines (without '\n') of each session on a card, in file order:
// every run of lines from `#DFR` through `#data`, as the card holds them.
std::vector<std::vector<std::string>> cardHeaders(const std::string& bytes) {
    std::vector<std::vector<std::string>> out;
    bool in_header = false;
    size_t start = 0;
    for (size_t nl = bytes.find('\n'); nl != std::string::npos; nl = bytes.find('\n', start)) {
        const std::string line = bytes.substr(start, nl - start);
        start = nl + 1;
        if (line.rfind("#DFR,", 0) == 0) {
            out.emplace_back();
            in_header = true;
        }
        if (in_header) out.back().push_back(line);
        if (line.rfind("#data*", 0) == 0) in_header = false;
    }
    return out;
}

// Sends `header`, polls until its reply has ended; returns the h payloads and
// the final line.
std::vector<std::string> askHeader(ProtoRig& r, std::string* final_line) {
    r.port.out.clear();
    r.port.in += "header\n";
    r.drain(1000);
    std::vector<std::string> lines;
    std::istringstream is(r.port.out);
    for (std::string l; std::getline(is, l);) {
        if (l.rfind("h ", 0) == 0) {
            lines.push_back(l.substr(2));
        } else {
            *final_line = l;
        }
    }
    return lines;
}

struct HeaderCase {
    const char* name;
    uint8_t gyro_id;
    bool no_mag;
    const char* mount;  // --mount text, or nullptr
};

}  // namespace

TEST_CASE("protocol header on the real recorder: the lines the card gets, before and during each session") {
    const HeaderCase cases[] = {
        {"L3GD20H, three sensors", 0xD7, false, nullptr},
        {"L3GD20, no magnetometer, mounted", 0xD4, true, "x=-y,y=+x,z=-z,offset_x_m=0.05,offset_z_m=-0.0125"},
    };
    for (const HeaderCase& hc : cases) {
        CAPTURE(hc.name);
        const std::string dir = tempDir();
        Options o;
        std::string err;
        if (hc.mount != nullptr) {
            const char* argv[] = {"nr", "--serve", "--mount", hc.mount};
            REQUIRE(parseOptions(4, const_cast<char**>(argv), o, err) == 0);
        }
        o.no_start = true;
        o.gyro_id = hc.gyro_id;
        o.no_mag = hc.no_mag;
        ProtoRig r(dir, o);
        r.spin_rad_s = 2.0;
        // Each session's header asked for before it starts and while it runs.
        std::vector<std::vector<std::string>> before, during;
        std::vector<std::string> before_fin, during_fin;
        auto ask = [&r](std::vector<std::vector<std::string>>& lines, std::vector<std::string>& fins) {
            std::string fin;
            lines.push_back(askHeader(r, &fin));
            fins.push_back(fin);
        };
        r.run(5);
        ask(before, before_fin);  // session 1 at 40 Hz
        r.port.in += "start\n";
        r.run(20);
        ask(during, during_fin);
        r.port.in += "rate 100\n";  // while recording: session 2 at once
        r.run(30);
        ask(during, during_fin);
        r.port.in += "stop\n";
        r.run(10);
        r.port.in += "rate 200\n";  // stopped: the next session's ODRs follow
        r.run(5);
        ask(before, before_fin);  // session 3 at 200 Hz
        r.port.in += "start\n";
        r.run(40);
        ask(during, during_fin);
        r.finish();

        const std::string bytes = readFile(dir + "/LOG00001.TXT");
        const auto card = cardHeaders(bytes);
        REQUIRE(card.size() == 3);
        for (size_t s = 0; s < 3; ++s) {
            CAPTURE(s);
            CHECK(during[s] == card[s]);
            const std::string sn = std::to_string(s + 1);
            CHECK(during_fin[s] == "ok header lines=" + std::to_string(card[s].size()) + " rec=1 session=" + sn);
            for (const auto& l : during[s]) CHECK(refLineChecksumOk(l));
        }
        CHECK(before[0] == card[0]);
        CHECK(before[1] == card[2]);
        CHECK(before_fin[0] == "ok header lines=11 rec=0 session=1");
        CHECK(before_fin[1] == "ok header lines=11 rec=0 session=3");
        // The card itself is sound and the rates are the asked ones.
        const Card parsed = parseCard(bytes);
        CHECK(parsed.bad_checksums == 0);
        REQUIRE(parsed.sessions.size() == 3);
        CHECK(parsed.sessions[1].header.at("#rate").at("nominal_hz") == "100");
        REQUIRE(during[1].size() == 11);
        CHECK(during[1][4].rfind("#rate,nominal_hz=100*", 0) == 0);
        // The automatic ODRs changed with the rate (40, 100, 200 Hz), so the
        // header asked for before session 3 had to predict them.
        const char* odr_gyro[3] = {"200", "400", "800"};
        const char* odr_gyro_old[3] = {"190", "380", "760"};
        const char* odr_accel[3] = {"400", "400", "1344"};
        for (size_t s = 0; s < 3; ++s) {
            CAPTURE(s);
            const std::string gyro_line = card[s][1], accel_line = card[s][2];
            const std::string g = hc.gyro_id == 0xD4 ? odr_gyro_old[s] : odr_gyro[s];
            CHECK(gyro_line.find(",odr_hz=" + g + ",") != std::string::npos);
            CHECK(accel_line.find(std::string(",odr_hz=") + odr_accel[s] + ",") != std::string::npos);
        }
        if (hc.no_mag) {
            CHECK(card[0][3].find("#sensor,name=mag,chip=LSM303DLHC,addr=0x1E,status=absent*") == 0);
            CHECK(card[0][6].rfind("#columns,seq,t_us,ax,ay,az,gx,gy,gz*", 0) == 0);
        }
        if (hc.mount != nullptr) {
            CHECK(card[0][5].rfind("#mount,x=-y,y=+x,z=-z,offset_x_m=0.05,offset_y_m=0,offset_z_m=-0.0125*", 0) == 0);
        }
        // Every line with `h ` and the newline fits a reply line.
        for (const auto& l : card[0]) CHECK(l.size() + 3 <= Protocol::kMaxOutLine);
    }
}

TEST_CASE("protocol header on the real recorder: aborted by Ctrl-C mid-reply, then whole again") {
    const std::string dir = tempDir();
    ProtoRig r(dir);
    REQUIRE(r.began == Status::Ok);
    for (int i = 0; i < 10; ++i) {
        r.tick();
        r.rig.rec.poll();
    }
    r.port.in += "header\n";
    for (int k = 0; k < 4; ++k) r.proto.poll();  // the command and a few lines
    r.port.in += "\x03status\n";
    for (int k = 0; k < 20; ++k) r.proto.poll();
    CHECK(r.port.out.find("\nerr aborted header session=1 after ") != std::string::npos);
    CHECK(r.port.out.find("\nok status rec=1 session=1 ") != std::string::npos);
    CHECK(r.port.out.find("ok header") == std::string::npos);
    std::string fin;
    const auto lines = askHeader(r, &fin);
    CHECK(fin == "ok header lines=11 rec=1 session=1");
    r.finish();
    const auto card = cardHeaders(readFile(dir + "/LOG00001.TXT"));
    REQUIRE(card.size() == 1);
    CHECK(lines == card[0]);
}

namespace {

// `line*HH`: the command-line checksum (XOR of the line's bytes), computed here.
std::string withSum(const std::string& line, unsigned wrong_by = 0) {
    unsigned x = 0;
    for (unsigned char c : line) x ^= c;
    char hh[3];
    std::snprintf(hh, sizeof(hh), "%02X", (x ^ wrong_by) & 0xFFu);
    return line + "*" + hh + "\n";
}

bool exists(const std::string& path) {
    struct stat sb;
    return ::stat(path.c_str(), &sb) == 0;
}

}  // namespace

TEST_CASE("protocol on the real recorder: command checksums; a damaged line changes nothing") {
    const std::string dir = tempDir();
    {
        FILE* f = std::fopen((dir + "/OLD.TXT").c_str(), "w");
        REQUIRE(f != nullptr);
        std::fputs("an old file\n", f);
        std::fclose(f);
    }
    ProtoRig r(dir);
    REQUIRE(r.began == Status::Ok);
    r.run(20);
    r.port.in += "id\n";
    r.run(2);
    CHECK(r.port.out.rfind("ok id device=dfr fw=", 0) == 0);
    CHECK(r.port.out.find(" build=test cmd_checksum=1 bget=512 bget_max=16384\n") != std::string::npos);

    // Wrong checksums: refused, nothing happens.
    r.port.out.clear();
    r.port.in += withSum("delete OLD.TXT", 0x04) + withSum("stop", 0x20) + withSum("rate 100", 0x01);
    r.run(5);
    CHECK(exists(dir + "/OLD.TXT"));
    CHECK(r.rig.rec.status().recording);
    CHECK(r.rig.rec.status().rate_hz == 40);
    size_t refused = 0;
    for (size_t p = r.port.out.find("err checksum line "); p != std::string::npos;
         p = r.port.out.find("err checksum line ", p + 1)) {
        ++refused;
    }
    CHECK(refused == 3);

    // Right ones: done.
    r.port.out.clear();
    r.port.in += withSum("stop");
    r.run(3);
    CHECK_FALSE(r.rig.rec.status().recording);
    r.port.in += withSum("start", 0x80);
    r.run(3);
    CHECK_FALSE(r.rig.rec.status().recording);
    r.port.in += withSum("delete old.txt");
    r.run(3);
    CHECK_FALSE(exists(dir + "/OLD.TXT"));
    r.port.in += withSum("start");
    r.run(30);
    CHECK(r.rig.rec.status().recording);
    CHECK(r.port.out.find("ok stop session=1") != std::string::npos);
    CHECK(r.port.out.find("ok delete name=OLD.TXT") != std::string::npos);
    CHECK(r.port.out.find("ok start") != std::string::npos);
    CHECK(r.proto.counters().checksum == 4);
    CHECK(r.proto.counters().checked == 3);

    // A suffixed transfer gives the card's bytes.
    r.finish();
    const std::string disk = readFile(dir + "/LOG00001.TXT");
    r.port.out.clear();
    r.port.in += withSum("get LOG00001.TXT 0 4000");
    r.drain(1000);
    int bad = 0;
    CHECK(dataOf(r.port.out, &bad) == disk.substr(0, 4000));
    CHECK(bad == 0);
    CHECK(r.port.out.find("ok get name=LOG00001.TXT offset=0 length=4000 crc=") != std::string::npos);
    const Card card = parseCard(disk);
    CHECK(card.sessions.size() == 2);
}

TEST_CASE("stream on the real recorder: every sample, in order, when ticks come in bursts") {
    const std::string dir = tempDir();
    Options o;
    o.rate_hz = 400;
    ProtoRig r(dir, o);
    REQUIRE(r.began == Status::Ok);
    r.spin_rad_s = 3.0;
    r.port.in += "stream on\n";
    for (int k = 0; k < 4; ++k) r.proto.poll();
    // The main loop is late (a card write, a long poll): up to 6 ticks pile up
    // in the live queue (it holds 8) before the protocol polls again.
    std::mt19937 rng(11);
    int ticks = 0;
    for (int burst = 0; burst < 200; ++burst) {
        const int n = 1 + int(rng() % 6);
        for (int i = 0; i < n; ++i) {
            r.tick();
            ++ticks;
        }
        r.rig.rec.poll();
        for (int k = 0; k < 8; ++k) r.proto.poll();
    }
    std::vector<long long> seqs;
    std::istringstream is(r.port.out);
    for (std::string l; std::getline(is, l);) {
        if (l.rfind("s ", 0) == 0) seqs.push_back(std::atoll(l.c_str() + 2));
    }
    REQUIRE(seqs.size() >= size_t(ticks - 1));  // the first may precede "stream on"
    for (size_t k = 1; k < seqs.size(); ++k) CHECK(seqs[k] == seqs[k - 1] + 1);
    CHECK(r.proto.counters().stream_skipped == 0);
    CHECK(seqs.back() == ticks - 1);
}
