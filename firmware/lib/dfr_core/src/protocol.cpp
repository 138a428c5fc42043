#include "protocol.h"

#include "crc32.h"
#include "line_builder.h"

namespace dfr {

// ---------------------------------------------------------------------------
// Small text helpers (no printf: it would cost kilobytes of flash).

namespace {

char lower(char c) { return (c >= 'A' && c <= 'Z') ? static_cast<char>(c - 'A' + 'a') : c; }
char upper(char c) { return (c >= 'a' && c <= 'z') ? static_cast<char>(c - 'a' + 'A') : c; }

bool equalsNoCase(const char* a, const char* b) {
    for (; *a && *b; ++a, ++b) {
        if (lower(*a) != lower(*b)) return false;
    }
    return *a == *b;
}

}  // namespace

bool protoParseU32(const char* s, uint32_t& out) {
    if (s == nullptr || *s == '\0') return false;
    uint64_t v = 0;
    int digits = 0;
    for (; *s; ++s) {
        if (*s < '0' || *s > '9') return false;
        v = v * 10u + static_cast<uint64_t>(*s - '0');
        if (++digits > 10 || v > 0xFFFFFFFFull) return false;
    }
    out = static_cast<uint32_t>(v);
    return true;
}

bool protoValidName(const char* s) {
    if (s == nullptr) return false;
    int base = 0, ext = 0;
    bool dot = false;
    for (; *s; ++s) {
        const char c = *s;
        const bool ok = (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') ||
                        c == '_' || c == '-';
        if (c == '.') {
            if (dot || base == 0) return false;
            dot = true;
        } else if (!ok) {
            return false;
        } else if (dot) {
            if (++ext > 3) return false;
        } else if (++base > 8) {
            return false;
        }
    }
    return base > 0 && (!dot || ext > 0);
}

// ---------------------------------------------------------------------------
// A reply line: the core's LineBuilder over a buffer of the longest line,
// keeping one byte for the '\n' that emit() adds. Content past the limit is
// dropped (every field we print is bounded, so that only guards against a bug).

class Protocol::Line : public LineBuilder {
public:
    Line() : LineBuilder(buf_, sizeof buf_, 1) {}

private:
    char buf_[kMaxOutLine];
};

// ---------------------------------------------------------------------------

void Protocol::emit(const char* text, size_t n) {
    // n + 1 for the line end; never overrun the ring, even if a caller forgot
    // to check for room (then the line is dropped and counted as an error).
    if (n + 1 > kOutBuf - out_used_) {
        ++counters_.errors;
        return;
    }
    size_t tail = (out_head_ + out_used_) % kOutBuf;
    for (size_t k = 0; k < n; ++k) {
        out_[tail] = static_cast<uint8_t>(text[k]);
        tail = (tail + 1) % kOutBuf;
    }
    out_[tail] = '\n';
    out_used_ += n + 1;
}

void Protocol::flush() {
    while (out_used_ > 0) {
        size_t space = port_.writeSpace();
        if (space == 0) return;
        size_t run = kOutBuf - out_head_;  // contiguous bytes before the wrap
        if (run > out_used_) run = out_used_;
        if (run > space) run = space;
        const size_t took = port_.writeBytes(out_ + out_head_, run);
        if (took == 0) return;
        out_head_ = (out_head_ + took) % kOutBuf;
        out_used_ -= took;
    }
}

void Protocol::error(const char* code, const char* msg1, const char* arg, const char* msg2) {
    Line l;
    l.text("err ").text(code).ch(' ').text(msg1);
    if (arg != nullptr) l.ch('"').text(arg).ch('"');
    if (msg2 != nullptr) l.text(msg2);
    emit(l.data(), l.size());
    ++counters_.errors;
}

void Protocol::resultError(ProtoResult r, const char* what) {
    switch (r) {
        case ProtoResult::Ok: break;
        case ProtoResult::NotFound: error("not_found", "no such file: ", what); break;
        case ProtoResult::Busy: error("busy", "in use by the recorder: ", what); break;
        case ProtoResult::State: error("state", what); break;
        case ProtoResult::OutOfRange: error("bad_argument", "the recorder refused ", what); break;
        case ProtoResult::NoCard: error("no_card", "card missing or not mounted; ", what); break;
        case ProtoResult::Io: error("io", "card error during ", what); break;
    }
}

void Protocol::banner() {
    ProtoIdentity id;
    target_.identity(id);
    Line l;
    l.text("# ").text(id.device).text(" fw ").text(id.fw_version).text(" protocol ")
        .u64(kProtocolVersion).text(": type help");
    emit(l.data(), l.size());
    flush();
}

void Protocol::poll() {
    flush();
    for (size_t k = 0; k < kMaxInputPerPoll; ++k) {
        if (!roomForLines(2)) break;  // a reply (and an abort notice) must fit
        int b;
        if (job_ == Job::None && held_ > 0) {
            b = held_buf_[held_head_];  // input that arrived during the last reply
            held_head_ = static_cast<uint8_t>((held_head_ + 1) % kHeldBytes);
            --held_;
        } else {
            b = port_.readByte();
            if (b < 0) break;
            if (job_ != Job::None) {
                // During a multi-line reply only Ctrl-C / CAN are acted on (they
                // stop it); other input is held, in order, until the reply ends.
                if (b == 0x03 || b == 0x18) {
                    abortJob();
                    dropHeldPartialLine();  // Ctrl-C discards the line typed so far
                    reportDropped(true);
                } else {
                    holdByte(static_cast<uint8_t>(b));
                }
                continue;
            }
        }
        const LineParser::Result r = parser_.feed(static_cast<uint8_t>(b));
        if (r == LineParser::Result::None) continue;
        ++line_no_;
        ++counters_.lines;
        if (r == LineParser::Result::Line) {
            uint8_t said = 0, actual = 0;
            const LineParser::Checksum c = parser_.takeChecksum(said, actual);
            if (c == LineParser::Checksum::Bad) {
                handleBadChecksum(said, actual);
            } else {
                if (c == LineParser::Checksum::Good) ++counters_.checked;
                handleLine(parser_.line());
            }
        } else if (r == LineParser::Result::Garbage) {
            handleGarbage();
        } else {
            handleTooLong();
        }
    }
    if (job_ != Job::None && roomForLines(dropped_ != 0 ? 2 : 1)) {
        stepJob();
        if (job_ == Job::None) reportDropped(false);
    }
    // (never inside a frame that goes out a sector at a time)
    if (stream_every_ != 0 && frame_left_ == 0 && roomForLines(1)) stepStream();
    flush();
}

void Protocol::handleGarbage() {
    ++counters_.garbage;
    Line l;
    l.text("err garbage line ").u64(line_no_).text(": byte 0x").hexDigits(parser_.badByte(), 2)
        .text(" at column ").u64(parser_.badColumn()).text(" is not printable ASCII; line ignored");
    emit(l.data(), l.size());
    ++counters_.errors;
}

void Protocol::handleTooLong() {
    ++counters_.too_long;
    Line l;
    l.text("err too_long line ").u64(line_no_).text(": ").u64(parser_.droppedLength())
        .text(" characters, the limit is ").u64(LineParser::kMaxLine).text("; line ignored");
    emit(l.data(), l.size());
    ++counters_.errors;
}

void Protocol::handleBadChecksum(uint8_t said, uint8_t actual) {
    ++counters_.checksum;
    Line l;
    l.text("err checksum line ").u64(line_no_).text(": the line says ").hexDigits(said, 2)
        .text(", its bytes give ").hexDigits(actual, 2).text("; line ignored");
    emit(l.data(), l.size());
    ++counters_.errors;
}

void Protocol::holdByte(uint8_t b) {
    if (dropped_ == 0 && held_ < kHeldBytes) {
        held_buf_[(held_head_ + held_) % kHeldBytes] = b;
        ++held_;
        return;
    }
    // More than the held input arrived during one reply. It is read on (so
    // that a Ctrl-C behind it still stops the reply at once) and dropped,
    // the held bytes with it: reportDropped() says so when the reply ends.
    if (dropped_ == 0) dropped_ = held_;
    held_ = 0;
    held_head_ = 0;
    if (dropped_ < 0xFFFFFFFFu) ++dropped_;
    drop_mid_line_ = !(b == '\n' || b == '\r');
}

void Protocol::dropHeldPartialLine() {
    uint8_t keep = held_;
    while (keep > 0) {
        const uint8_t c = held_buf_[(held_head_ + keep - 1) % kHeldBytes];
        if (c == '\n' || c == '\r') break;
        --keep;
    }
    held_ = keep;
}

void Protocol::reportDropped(bool by_ctrl_c) {
    if (dropped_ == 0) return;
    Line l;
    l.text("err overflow ").u64(dropped_).text(" bytes received during a reply were dropped (")
        .u64(kHeldBytes).text(" are held); nothing of them ran");
    emit(l.data(), l.size());
    ++counters_.errors;
    ++counters_.overflows;
    // The line those bytes belonged to goes on after the reply: ignore it up
    // to its end (after a Ctrl-C the next bytes are a new line anyway).
    if (!by_ctrl_c && drop_mid_line_) parser_.discardLine();
    if (by_ctrl_c) parser_.reset();
    dropped_ = 0;
    drop_mid_line_ = false;
}

void Protocol::abortJob() {
    endPartialFrame();
    Line l;
    if (job_ == Job::Get) {
        l.text("err aborted get ").text(job_name_).text(" stopped at offset ").u64(job_offset_)
            .text(" (Ctrl-C)");
    } else if (job_ == Job::Header) {
        l.text("err aborted header").kv("session", job_session_).text(" after ").u64(job_index_)
            .text(" lines (Ctrl-C)");
    } else {
        l.text("err aborted list (Ctrl-C)");
    }
    emit(l.data(), l.size());
    ++counters_.errors;
    ++counters_.aborted;
    job_ = Job::None;
}

void Protocol::handleLine(char* text) {
    // Split on spaces in place: at most kMaxArgs words.
    constexpr int kMaxArgs = 5;
    char* argv[kMaxArgs] = {};
    int argc = 0;
    char* p = text;
    while (*p) {
        while (*p == ' ') *p++ = '\0';
        if (*p == '\0') break;
        if (argc == kMaxArgs) {
            ++counters_.bad_args;
            error("bad_argument", "too many words in the line (at most 4 arguments)");
            return;
        }
        argv[argc++] = p;
        while (*p && *p != ' ') ++p;
    }
    if (argc == 0) return;  // only spaces: like an empty line
    const char* cmd = argv[0];
    char** args = argv + 1;
    const int nargs = argc - 1;

    auto noArgs = [&](const char* name) {
        if (nargs == 0) return true;
        ++counters_.bad_args;
        error("bad_argument", name, nullptr, " takes no arguments");
        return false;
    };

    if (equalsNoCase(cmd, "help") || equalsNoCase(cmd, "?")) {
        if (noArgs("help")) cmdHelp();
    } else if (equalsNoCase(cmd, "id") || equalsNoCase(cmd, "identify") ||
               equalsNoCase(cmd, "version")) {
        if (noArgs("id")) cmdId();
    } else if (equalsNoCase(cmd, "status") || equalsNoCase(cmd, "stat")) {
        if (noArgs("status")) cmdStatus();
    } else if (equalsNoCase(cmd, "list") || equalsNoCase(cmd, "ls")) {
        if (noArgs("list")) {
            job_ = Job::List;
            job_index_ = 0;
            ++counters_.commands_ok;
        }
    } else if (equalsNoCase(cmd, "get")) {
        cmdGet(args, nargs, false);
    } else if (equalsNoCase(cmd, "bget")) {
        cmdGet(args, nargs, true);
    } else if (equalsNoCase(cmd, "delete") || equalsNoCase(cmd, "del") || equalsNoCase(cmd, "rm")) {
        cmdDelete(args, nargs);
    } else if (equalsNoCase(cmd, "start")) {
        if (!noArgs("start")) return;
        const ProtoResult r = target_.startRecording();
        if (r != ProtoResult::Ok) {
            resultError(r, r == ProtoResult::State ? "already recording" : "start");
            return;
        }
        ProtoStatus st;
        target_.status(st);
        Line l;
        l.text("ok start").kv("session", st.session).kv("rate_hz", st.rate_hz).kv("file", st.file);
        emit(l.data(), l.size());
        ++counters_.commands_ok;
    } else if (equalsNoCase(cmd, "stop")) {
        if (!noArgs("stop")) return;
        ProtoStatus before;
        target_.status(before);
        const ProtoResult r = target_.stopRecording();
        if (r != ProtoResult::Ok) {
            resultError(r, r == ProtoResult::State ? "not recording" : "stop");
            return;
        }
        Line l;
        l.text("ok stop").kv("session", before.session).kv("samples", before.seq);
        emit(l.data(), l.size());
        ++counters_.commands_ok;
    } else if (equalsNoCase(cmd, "rate")) {
        cmdRate(args, nargs);
    } else if (equalsNoCase(cmd, "stream")) {
        cmdStream(args, nargs);
    } else if (equalsNoCase(cmd, "header") || equalsNoCase(cmd, "hdr")) {
        if (noArgs("header")) cmdHeader();
    } else {
        ++counters_.unknown;
        error("unknown_command", "", cmd, " (type help)");
    }
}

void Protocol::cmdHelp() {
    static const char kHelp[] =
        "ok help commands: id | status | list | get NAME [OFFSET [LENGTH]] | bget NAME [OFFSET "
        "[LENGTH [FRAME]]] | delete NAME | "
        "start | stop | rate [HZ] | stream [on|off|N] | header | help";
    emit(kHelp, sizeof(kHelp) - 1);
    ++counters_.commands_ok;
}

void Protocol::cmdId() {
    ProtoIdentity id;
    target_.identity(id);
    Line l;
    l.text("ok id").kv("device", id.device).kv("fw", id.fw_version).kv("protocol", kProtocolVersion)
        .kv("card_format", id.card_format).kv("build", id.build).kv("cmd_checksum", 1u)
        .kv("bget", kBinChunkBytes).kv("bget_max", kBinMaxFrameBytes);
    emit(l.data(), l.size());
    ++counters_.commands_ok;
}

void Protocol::cmdStatus() {
    ProtoStatus st;
    target_.status(st);
    Line l;
    l.text("ok status").kv("rec", st.recording ? 1u : 0u).kv("session", st.session)
        .kv("rate_hz", st.rate_hz).kv("seq", st.seq).kv("logged", st.samples_logged)
        .kv("lost_overflow", st.lost_overflow).kv("lost_card", st.lost_card)
        .kv("lost_sensor", st.lost_sensor).kv("buf_used", st.buf_used).kv("buf_hwm", st.buf_hwm)
        .kv("buf_cap", st.buf_capacity).kv("card", st.card)
        .kv("file", (st.file && *st.file) ? st.file : "-").kv("file_bytes", st.file_bytes)
        .kv("gyro", st.gyro).kv("accel", st.accel).kv("mag", st.mag).kv("faults", st.faults)
        .kv("uptime_us", st.uptime_us).kv("rx_lines", counters_.lines)
        .kv("rx_errors", counters_.errors).kv("stream", stream_every_);
    emit(l.data(), l.size());
    ++counters_.commands_ok;
}

namespace {

// Copy a validated 8.3 name, upper-cased (file names are case-insensitive).
void copyName(char (&dst)[kMaxFileName + 1], const char* src) {
    size_t k = 0;
    for (; src[k] && k < kMaxFileName; ++k) dst[k] = upper(src[k]);
    dst[k] = '\0';
}

}  // namespace

void Protocol::cmdGet(char** argv, int argc, bool binary) {
    if (argc < 1) {
        ++counters_.bad_args;
        error("bad_argument", "get needs a file name: get NAME [OFFSET [LENGTH]]");
        return;
    }
    if (argc > (binary ? 4 : 3)) {
        ++counters_.bad_args;
        error("bad_argument", binary ? "too many arguments: bget NAME [OFFSET [LENGTH [FRAME]]]"
                                     : "too many arguments: get NAME [OFFSET [LENGTH]]");
        return;
    }
    if (!protoValidName(argv[0])) {
        ++counters_.bad_args;
        error("bad_argument", "not an 8.3 file name: ", argv[0]);
        return;
    }
    uint32_t offset = 0, length = 0;
    if (argc >= 2 && !protoParseU32(argv[1], offset)) {
        ++counters_.bad_args;
        error("bad_argument", "OFFSET must be a decimal byte count, got ", argv[1]);
        return;
    }
    // LENGTH `-`: to the end, as without it (so that FRAME can follow)
    const bool bounded = argc >= 3 && !(argv[2][0] == '-' && argv[2][1] == '\0');
    if (bounded && (!protoParseU32(argv[2], length) || length == 0)) {
        ++counters_.bad_args;
        error("bad_argument", "LENGTH must be a positive decimal byte count or -, got ", argv[2]);
        return;
    }
    uint32_t frame = kBinChunkBytes;
    if (argc >= 4 &&
        (!protoParseU32(argv[3], frame) || frame == 0 || frame > kBinMaxFrameBytes)) {
        ++counters_.bad_args;
        error("bad_argument", "FRAME must be a frame size from 1 to 16384 bytes, got ", argv[3]);
        return;
    }
    char name[kMaxFileName + 1];
    copyName(name, argv[0]);
    uint32_t size = 0;
    const ProtoResult r = target_.fileSize(name, size);
    if (r != ProtoResult::Ok) {
        resultError(r, name);
        return;
    }
    if (offset > size) {
        ++counters_.bad_args;
        Line l;
        l.text("err bad_argument offset ").u64(offset).text(" is past the end of ").text(name)
            .text(" (size ").u64(size).ch(')');
        emit(l.data(), l.size());
        ++counters_.errors;
        return;
    }
    uint32_t end = size;
    if (bounded && length < size - offset) end = offset + length;
    for (size_t k = 0; k < sizeof(job_name_); ++k) job_name_[k] = name[k];
    job_ = Job::Get;
    job_start_ = offset;
    job_offset_ = offset;
    job_end_ = end;
    job_crc_ = 0;
    job_binary_ = binary;
    job_frame_ = frame;
    job_flip_ = argc >= 4 ? kBinFlip : 0;  // FRAME given: the flipped frames
    frame_left_ = 0;
    Line l;
    l.text("begin").kv("name", name).kv("offset", offset).kv("length", end - offset)
        .kv("size", size);
    if (binary) l.kv("frames", frame);
    if (job_flip_ != 0) l.kv("flip", job_flip_);
    emit(l.data(), l.size());
    ++counters_.commands_ok;
}

void Protocol::cmdDelete(char** argv, int argc) {
    if (argc != 1) {
        ++counters_.bad_args;
        error("bad_argument", "delete takes exactly one file name: delete NAME");
        return;
    }
    if (!protoValidName(argv[0])) {
        ++counters_.bad_args;
        error("bad_argument", "not an 8.3 file name: ", argv[0]);
        return;
    }
    char name[kMaxFileName + 1];
    copyName(name, argv[0]);
    const ProtoResult r = target_.deleteFile(name);
    if (r != ProtoResult::Ok) {
        resultError(r, name);
        return;
    }
    Line l;
    l.text("ok delete").kv("name", name);
    emit(l.data(), l.size());
    ++counters_.commands_ok;
}

static_assert(Protocol::kBinMaxFrameBytes == 16384, "cmdGet's error message names the limit");
static_assert(Protocol::kBinMaxFrameBytes <= 0xFFFF, "the frame's length field is 16 bits");

static_assert(kMinRate_hz == 10 && kMaxRate_hz == 400, "cmdRate's error message names the limits");

void Protocol::cmdRate(char** argv, int argc) {
    if (argc > 1) {
        ++counters_.bad_args;
        error("bad_argument", "too many arguments: rate [HZ]");
        return;
    }
    uint32_t hz = 0;
    if (argc == 1) {
        if (!protoParseU32(argv[0], hz) || hz < kMinRate_hz || hz > kMaxRate_hz) {
            ++counters_.bad_args;
            error("bad_argument", "rate must be an integer from 10 to 400 Hz, got ", argv[0]);
            return;
        }
        const ProtoResult r = target_.setRate(hz);
        if (r != ProtoResult::Ok) {
            resultError(r, "rate");
            return;
        }
    }
    ProtoStatus st;
    target_.status(st);
    // A new rate is reported as accepted; the recorder applies it at its next
    // tick (starting a new session when recording), status shows it then.
    Line l;
    l.text("ok rate").kv("hz", argc == 1 ? hz : st.rate_hz).kv("rec", st.recording ? 1u : 0u);
    emit(l.data(), l.size());
    ++counters_.commands_ok;
}

void Protocol::cmdStream(char** argv, int argc) {
    if (argc > 1) {
        ++counters_.bad_args;
        error("bad_argument", "too many arguments: stream [on|off|N]");
        return;
    }
    if (argc == 1) {
        uint32_t every = 0;
        if (equalsNoCase(argv[0], "on")) {
            every = 1;
        } else if (equalsNoCase(argv[0], "off")) {
            every = 0;
        } else if (!protoParseU32(argv[0], every) || every > kMaxStreamEvery) {
            ++counters_.bad_args;
            error("bad_argument", "stream takes on, off or N = every Nth sample (0..1000), got ",
                  argv[0]);
            return;
        }
        if (stream_every_ == 0) stream_have_ = false;  // switched on: start at the latest
        if ((stream_every_ == 0) != (every == 0)) target_.setStreaming(every != 0);
        stream_every_ = every;
    }
    Line l;
    l.text("ok stream").kv("every", stream_every_);
    emit(l.data(), l.size());
    ++counters_.commands_ok;
}

void Protocol::cmdHeader() {
    uint32_t session = 0;
    bool recording = false;
    const ProtoResult r = target_.headerBegin(session, recording);
    if (r != ProtoResult::Ok) {
        resultError(r, "no session header yet (recorder not started)");
        return;
    }
    job_ = Job::Header;
    job_index_ = 0;
    job_session_ = session;
    job_recording_ = recording;
    ++counters_.commands_ok;
}

void Protocol::stepJob() {
    Line l;
    if (job_ == Job::Header) {
        // One `h` line per poll; the ok line after the last one.
        size_t n = 0;
        if (job_index_ <= 0xFFu) {
            l.text("h ");
            n = target_.headerLine(static_cast<uint8_t>(job_index_), l.tail(), l.room());
        }
        if (n > l.room()) {  // the target broke its contract: say so, never cut a line
            Line bad;
            bad.text("err io header line ").u64(job_index_).text(" longer than the line limit");
            emit(bad.data(), bad.size());
            ++counters_.errors;
            job_ = Job::None;
            return;
        }
        if (n == 0) {
            Line done;
            done.text("ok header").kv("lines", job_index_).kv("rec", job_recording_ ? 1u : 0u)
                .kv("session", job_session_);
            emit(done.data(), done.size());
            job_ = Job::None;
            return;
        }
        l.grow(n);
        emit(l.data(), l.size());
        ++job_index_;
        return;
    }
    if (job_ == Job::List) {
        ProtoFileInfo info;
        if (target_.fileAt(job_index_, info)) {
            info.name[sizeof(info.name) - 1] = '\0';
            l.text("file ").text(info.name).ch(' ').u64(info.size);
            ++job_index_;
        } else {
            l.text("ok list").kv("files", job_index_);
            job_ = Job::None;
        }
        emit(l.data(), l.size());
        return;
    }
    stepGet();
}

static_assert((Protocol::kOutBuf & (Protocol::kOutBuf - 1)) == 0, "the ring wraps by masking");
static_assert(Protocol::kMaxBinFrame <= Protocol::kOutBuf, "a frame step must fit the output ring");
static_assert(Protocol::kBinChunkBytes <= Protocol::kBinMaxFrameBytes, "the default frame is allowed");

void Protocol::putByte(uint8_t b) {
    out_[(out_head_ + out_used_) & (kOutBuf - 1)] = b;
    ++out_used_;
}

void Protocol::putStuffed(const uint8_t* p, size_t n, uint8_t flip) {
    // Only called with 2 * n bytes free in the ring. Every escaped byte is
    // below 0x20, so text costs one compare per byte.
    size_t t = (out_head_ + out_used_) & (kOutBuf - 1);
    size_t used = out_used_;
    for (size_t k = 0; k < n; ++k) {
        uint8_t b = p[k] ^ flip;
        if (b < 0x20 && binEscaped(b)) {
            out_[t] = kBinEscape;
            t = (t + 1) & (kOutBuf - 1);
            ++used;
            b ^= 0x40;
        }
        out_[t] = b;
        t = (t + 1) & (kOutBuf - 1);
        ++used;
    }
    out_used_ = used;
}

void Protocol::endPartialFrame() {
    // A frame cut short (Ctrl-C, a failed read) ends with its line end, so
    // the next line starts on its own; its receiver finds it short.
    if (frame_left_ == 0) return;
    putByte('\n');
    frame_left_ = 0;
}

void Protocol::failRead(ProtoResult r) {
    // A read of the file under transfer failed (or returned nothing or too
    // much): the job ends with one `err io` line naming the file and offset.
    Line l;
    l.text("err io reading ").text(job_name_).text(" failed at offset ").u64(job_offset_);
    if (r == ProtoResult::Ok) l.text(" (file shorter than announced)");
    emit(l.data(), l.size());
    ++counters_.errors;
    job_ = Job::None;
}

void Protocol::stepFrame() {
    // One sector (at most kBinChunkBytes) of the frame under way, starting a
    // frame first when none is: its header before, its CRC-32 and line end
    // after its last byte. A 512-byte frame is one step, so it goes into the
    // ring whole. The CRC covers the header too: a damaged offset or length
    // is caught like a damaged byte.
    if (kOutBuf - out_used_ < kMaxBinFrame) return;  // wait for room
    const bool starting = frame_left_ == 0;
    uint32_t left = frame_left_;
    if (starting) {
        left = job_end_ - job_offset_;
        if (left > job_frame_) left = job_frame_;
    }
    uint8_t chunk[kBinChunkBytes];
    const uint32_t want = left < kBinChunkBytes ? left : kBinChunkBytes;
    uint32_t got = 0;
    const ProtoResult r = target_.readFile(job_name_, job_offset_, chunk, want, got);
    if (r != ProtoResult::Ok || got == 0 || got > want) {
        endPartialFrame();
        failRead(r);
        return;
    }
    if (starting) {
        if (got < want) left = got;  // a short read: a short frame (as a 512-byte one always was)
        uint8_t head[kBinFrameHeader];
        for (int k = 0; k < 4; ++k) head[k] = static_cast<uint8_t>(job_offset_ >> (8 * k));
        head[4] = static_cast<uint8_t>(left);
        head[5] = static_cast<uint8_t>(left >> 8);
        putByte(kBinSync);
        putStuffed(head, sizeof head, job_flip_);
        frame_crc_ = crc32(head, sizeof head);
    }
    // A short read later in a large frame: its rest comes next step (a file
    // that ends early is an `err io` above, the frame cut short).
    frame_crc_ = crc32Update(frame_crc_, chunk, got);
    job_crc_ = crc32Update(job_crc_, chunk, got);
    putStuffed(chunk, got, job_flip_);
    job_offset_ += got;
    frame_left_ = left - got;
    if (frame_left_ != 0) return;
    uint8_t tail[4];
    for (int k = 0; k < 4; ++k) tail[k] = static_cast<uint8_t>(frame_crc_ >> (8 * k));
    putStuffed(tail, sizeof tail, job_flip_);
    putByte('\n');
    ++counters_.chunks;
}

void Protocol::stepGet() {
    Line l;
    if (job_offset_ >= job_end_) {
        l.text("ok get").kv("name", job_name_).kv("offset", job_start_)
            .kv("length", job_end_ - job_start_).text(" crc=").hexDigits(job_crc_, 8);
        emit(l.data(), l.size());
        job_ = Job::None;
        return;
    }
    if (job_binary_) {
        stepFrame();
        return;
    }
    uint8_t chunk[kChunkBytes];
    uint32_t want = job_end_ - job_offset_;
    if (want > kChunkBytes) want = kChunkBytes;
    uint32_t got = 0;
    const ProtoResult r = target_.readFile(job_name_, job_offset_, chunk, want, got);
    if (r != ProtoResult::Ok || got == 0 || got > want) {
        failRead(r);
        return;
    }
    job_crc_ = crc32Update(job_crc_, chunk, got);
    const uint32_t crc = crc32(chunk, got);
    l.text("data ").u64(job_offset_).ch(' ').hexDigits(crc, 8).ch(' ');
    for (uint32_t k = 0; k < got; ++k) l.hexDigits(chunk[k], 2);
    emit(l.data(), l.size());
    job_offset_ += got;
    ++counters_.chunks;
}

void Protocol::stepStream() {
    ProtoSample s;
    if (!target_.nextStreamSample(s)) return;
    if (stream_have_ && s.session == stream_session_ && s.seq <= stream_last_seq_) return;
    if (stream_have_ && s.session == stream_session_ && s.seq < stream_last_seq_ + stream_every_) {
        return;
    }
    if (stream_have_ && s.session == stream_session_) {
        const uint64_t due = stream_last_seq_ + stream_every_;
        counters_.stream_skipped += static_cast<uint32_t>(s.seq - due);
    }
    stream_have_ = true;
    stream_session_ = s.session;
    stream_last_seq_ = s.seq;
    Line l;
    l.text("s ").u64(s.seq).ch(' ').u64(s.t_us);
    for (int k = 0; k < 3; ++k) l.ch(' ').i32(s.acc[k]);
    for (int k = 0; k < 3; ++k) l.ch(' ').i32(s.gyro[k]);
    if (s.has_mag) {
        for (int k = 0; k < 3; ++k) l.ch(' ').i32(s.mag[k]);
    }
    emit(l.data(), l.size());
    ++counters_.stream_lines;
}

}  // namespace dfr
