#include "protocol.h"

#include "crc32.h"

namespace dfr {

// ---------------------------------------------------------------------------
// Small text helpers (no printf: it would cost kilobytes of flash).

namespace {

char lower(char c) { return (c >= 'A' && c <= 'Z') ? static_cast<char>(c - 'A' + 'a') : c; }
char upper(char c) { return (c >= 'a' && c <= 'z') ? static_cast<char>(c - 'a' + 'A') : c; }

bool eq_ci(const char* a, const char* b) {
    for (; *a && *b; ++a, ++b) {
        if (lower(*a) != lower(*b)) return false;
    }
    return *a == *b;
}

const char kHex[] = "0123456789ABCDEF";

}  // namespace

bool proto_parse_u32(const char* s, uint32_t& out) {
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

bool proto_valid_name(const char* s) {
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
// Output line builder: appends, truncating silently at the line limit (every
// field we print is bounded, so truncation only guards against a bug).

class Protocol::Line {
public:
    Line& s(const char* text) {
        if (text == nullptr) return *this;
        while (*text) c(*text++);
        return *this;
    }
    Line& c(char ch) {
        if (n_ < kMaxOutLine - 1) buf_[n_++] = ch;
        return *this;
    }
    Line& u(uint64_t v) {
        char tmp[20];
        int k = 0;
        do {
            tmp[k++] = static_cast<char>('0' + static_cast<int>(v % 10u));
            v /= 10u;
        } while (v != 0 && k < 20);
        while (k > 0) c(tmp[--k]);
        return *this;
    }
    Line& i(int32_t v) {
        if (v < 0) {
            c('-');
            return u(static_cast<uint64_t>(-(static_cast<int64_t>(v))));
        }
        return u(static_cast<uint64_t>(v));
    }
    Line& hex32(uint32_t v) {
        for (int sh = 28; sh >= 0; sh -= 4) c(kHex[(v >> sh) & 0xFu]);
        return *this;
    }
    Line& hex8(uint8_t v) { return c(kHex[v >> 4]).c(kHex[v & 0xFu]); }
    Line& kv(const char* key, uint64_t v) { return c(' ').s(key).c('=').u(v); }
    Line& kv(const char* key, const char* v) { return c(' ').s(key).c('=').s(v); }
    // Free space at the end, for a caller that writes text there itself and
    // then commits it with grow().
    char* tail() { return buf_ + n_; }
    size_t room() const { return kMaxOutLine - 1 - n_; }
    void grow(size_t k) { n_ += k <= room() ? k : room(); }
    const char* data() const { return buf_; }
    size_t size() const { return n_; }

private:
    char buf_[kMaxOutLine];
    size_t n_ = 0;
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
        size_t space = port_.write_space();
        if (space == 0) return;
        size_t run = kOutBuf - out_head_;  // contiguous bytes before the wrap
        if (run > out_used_) run = out_used_;
        if (run > space) run = space;
        const size_t took = port_.write_bytes(out_ + out_head_, run);
        if (took == 0) return;
        out_head_ = (out_head_ + took) % kOutBuf;
        out_used_ -= took;
    }
}

void Protocol::error(const char* code, const char* msg1, const char* arg, const char* msg2) {
    Line l;
    l.s("err ").s(code).c(' ').s(msg1);
    if (arg != nullptr) l.c('"').s(arg).c('"');
    if (msg2 != nullptr) l.s(msg2);
    emit(l.data(), l.size());
    ++counters_.errors;
}

void Protocol::result_error(ProtoResult r, const char* what) {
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
    l.s("# ").s(id.device).s(" fw ").s(id.fw_version).s(" protocol ").u(kProtocolVersion)
        .s(": type help");
    emit(l.data(), l.size());
    flush();
}

void Protocol::poll() {
    flush();
    for (size_t k = 0; k < kMaxInputPerPoll; ++k) {
        if (!room_for_lines(2)) break;  // a reply (and an abort notice) must fit
        int b;
        if (job_ == Job::None && held_ > 0) {
            b = held_buf_[held_head_];  // input that arrived during the last reply
            held_head_ = static_cast<uint8_t>((held_head_ + 1) % kHeldBytes);
            --held_;
        } else {
            if (job_ != Job::None && held_ == kHeldBytes) break;  // wait for the reply's end
            b = port_.read_byte();
            if (b < 0) break;
            if (job_ != Job::None) {
                // During a multi-line reply only Ctrl-C / CAN are acted on (they
                // stop it); other input is held, in order, until the reply ends.
                if (b == 0x03 || b == 0x18) {
                    abort_job();
                } else {
                    held_buf_[(held_head_ + held_) % kHeldBytes] = static_cast<uint8_t>(b);
                    ++held_;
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
            const LineParser::Checksum c = parser_.take_checksum(said, actual);
            if (c == LineParser::Checksum::Bad) {
                handle_bad_checksum(said, actual);
            } else {
                if (c == LineParser::Checksum::Good) ++counters_.checked;
                handle_line(parser_.line());
            }
        } else if (r == LineParser::Result::Garbage) {
            handle_garbage();
        } else {
            handle_too_long();
        }
    }
    if (job_ != Job::None && room_for_lines(1)) step_job();
    if (stream_every_ != 0 && room_for_lines(1)) step_stream();
    flush();
}

void Protocol::handle_garbage() {
    ++counters_.garbage;
    Line l;
    l.s("err garbage line ").u(line_no_).s(": byte 0x").hex8(parser_.bad_byte()).s(" at column ")
        .u(parser_.bad_column()).s(" is not printable ASCII; line ignored");
    emit(l.data(), l.size());
    ++counters_.errors;
}

void Protocol::handle_too_long() {
    ++counters_.too_long;
    Line l;
    l.s("err too_long line ").u(line_no_).s(": ").u(parser_.dropped_length())
        .s(" characters, the limit is ").u(LineParser::kMaxLine).s("; line ignored");
    emit(l.data(), l.size());
    ++counters_.errors;
}

void Protocol::handle_bad_checksum(uint8_t said, uint8_t actual) {
    ++counters_.checksum;
    Line l;
    l.s("err checksum line ").u(line_no_).s(": the line says ").hex8(said)
        .s(", its bytes give ").hex8(actual).s("; line ignored");
    emit(l.data(), l.size());
    ++counters_.errors;
}

void Protocol::abort_job() {
    Line l;
    if (job_ == Job::Get) {
        l.s("err aborted get ").s(job_name_).s(" stopped at offset ").u(job_offset_)
            .s(" (Ctrl-C)");
    } else if (job_ == Job::Header) {
        l.s("err aborted header").kv("session", job_session_).s(" after ").u(job_index_)
            .s(" lines (Ctrl-C)");
    } else {
        l.s("err aborted list (Ctrl-C)");
    }
    emit(l.data(), l.size());
    ++counters_.errors;
    ++counters_.aborted;
    job_ = Job::None;
}

void Protocol::handle_line(char* text) {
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

    auto no_args = [&](const char* name) {
        if (nargs == 0) return true;
        ++counters_.bad_args;
        error("bad_argument", name, nullptr, " takes no arguments");
        return false;
    };

    if (eq_ci(cmd, "help") || eq_ci(cmd, "?")) {
        if (no_args("help")) cmd_help();
    } else if (eq_ci(cmd, "id") || eq_ci(cmd, "identify") || eq_ci(cmd, "version")) {
        if (no_args("id")) cmd_id();
    } else if (eq_ci(cmd, "status") || eq_ci(cmd, "stat")) {
        if (no_args("status")) cmd_status();
    } else if (eq_ci(cmd, "list") || eq_ci(cmd, "ls")) {
        if (no_args("list")) {
            job_ = Job::List;
            job_index_ = 0;
            ++counters_.commands_ok;
        }
    } else if (eq_ci(cmd, "get")) {
        cmd_get(args, nargs);
    } else if (eq_ci(cmd, "delete") || eq_ci(cmd, "del") || eq_ci(cmd, "rm")) {
        cmd_delete(args, nargs);
    } else if (eq_ci(cmd, "start")) {
        if (!no_args("start")) return;
        const ProtoResult r = target_.start_recording();
        if (r != ProtoResult::Ok) {
            result_error(r, r == ProtoResult::State ? "already recording" : "start");
            return;
        }
        ProtoStatus st;
        target_.status(st);
        Line l;
        l.s("ok start").kv("session", st.session).kv("rate_hz", st.rate_hz).kv("file", st.file);
        emit(l.data(), l.size());
        ++counters_.commands_ok;
    } else if (eq_ci(cmd, "stop")) {
        if (!no_args("stop")) return;
        ProtoStatus before;
        target_.status(before);
        const ProtoResult r = target_.stop_recording();
        if (r != ProtoResult::Ok) {
            result_error(r, r == ProtoResult::State ? "not recording" : "stop");
            return;
        }
        Line l;
        l.s("ok stop").kv("session", before.session).kv("samples", before.seq);
        emit(l.data(), l.size());
        ++counters_.commands_ok;
    } else if (eq_ci(cmd, "rate")) {
        cmd_rate(args, nargs);
    } else if (eq_ci(cmd, "stream")) {
        cmd_stream(args, nargs);
    } else if (eq_ci(cmd, "header") || eq_ci(cmd, "hdr")) {
        if (no_args("header")) cmd_header();
    } else {
        ++counters_.unknown;
        error("unknown_command", "", cmd, " (type help)");
    }
}

void Protocol::cmd_help() {
    static const char kHelp[] =
        "ok help commands: id | status | list | get NAME [OFFSET [LENGTH]] | delete NAME | "
        "start | stop | rate [HZ] | stream [on|off|N] | header | help";
    emit(kHelp, sizeof(kHelp) - 1);
    ++counters_.commands_ok;
}

void Protocol::cmd_id() {
    ProtoIdentity id;
    target_.identity(id);
    Line l;
    l.s("ok id").kv("device", id.device).kv("fw", id.fw_version).kv("protocol", kProtocolVersion)
        .kv("card_format", id.card_format).kv("build", id.build).kv("cmd_checksum", 1u);
    emit(l.data(), l.size());
    ++counters_.commands_ok;
}

void Protocol::cmd_status() {
    ProtoStatus st;
    target_.status(st);
    Line l;
    l.s("ok status").kv("rec", st.recording ? 1u : 0u).kv("session", st.session)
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
void copy_name(char (&dst)[13], const char* src) {
    size_t k = 0;
    for (; src[k] && k < 12; ++k) dst[k] = upper(src[k]);
    dst[k] = '\0';
}

}  // namespace

void Protocol::cmd_get(char** argv, int argc) {
    if (argc < 1) {
        ++counters_.bad_args;
        error("bad_argument", "get needs a file name: get NAME [OFFSET [LENGTH]]");
        return;
    }
    if (argc > 3) {
        ++counters_.bad_args;
        error("bad_argument", "too many arguments: get NAME [OFFSET [LENGTH]]");
        return;
    }
    if (!proto_valid_name(argv[0])) {
        ++counters_.bad_args;
        error("bad_argument", "not an 8.3 file name: ", argv[0]);
        return;
    }
    uint32_t offset = 0, length = 0;
    if (argc >= 2 && !proto_parse_u32(argv[1], offset)) {
        ++counters_.bad_args;
        error("bad_argument", "OFFSET must be a decimal byte count, got ", argv[1]);
        return;
    }
    if (argc >= 3 && (!proto_parse_u32(argv[2], length) || length == 0)) {
        ++counters_.bad_args;
        error("bad_argument", "LENGTH must be a positive decimal byte count, got ", argv[2]);
        return;
    }
    char name[13];
    copy_name(name, argv[0]);
    uint32_t size = 0;
    const ProtoResult r = target_.file_size(name, size);
    if (r != ProtoResult::Ok) {
        result_error(r, name);
        return;
    }
    if (offset > size) {
        ++counters_.bad_args;
        Line l;
        l.s("err bad_argument offset ").u(offset).s(" is past the end of ").s(name)
            .s(" (size ").u(size).c(')');
        emit(l.data(), l.size());
        ++counters_.errors;
        return;
    }
    uint32_t end = size;
    if (argc >= 3 && length < size - offset) end = offset + length;
    for (size_t k = 0; k < sizeof(job_name_); ++k) job_name_[k] = name[k];
    job_ = Job::Get;
    job_start_ = offset;
    job_offset_ = offset;
    job_end_ = end;
    job_crc_ = 0;
    Line l;
    l.s("begin").kv("name", name).kv("offset", offset).kv("length", end - offset)
        .kv("size", size);
    emit(l.data(), l.size());
    ++counters_.commands_ok;
}

void Protocol::cmd_delete(char** argv, int argc) {
    if (argc != 1) {
        ++counters_.bad_args;
        error("bad_argument", "delete takes exactly one file name: delete NAME");
        return;
    }
    if (!proto_valid_name(argv[0])) {
        ++counters_.bad_args;
        error("bad_argument", "not an 8.3 file name: ", argv[0]);
        return;
    }
    char name[13];
    copy_name(name, argv[0]);
    const ProtoResult r = target_.delete_file(name);
    if (r != ProtoResult::Ok) {
        result_error(r, name);
        return;
    }
    Line l;
    l.s("ok delete").kv("name", name);
    emit(l.data(), l.size());
    ++counters_.commands_ok;
}

void Protocol::cmd_rate(char** argv, int argc) {
    if (argc > 1) {
        ++counters_.bad_args;
        error("bad_argument", "too many arguments: rate [HZ]");
        return;
    }
    uint32_t hz = 0;
    if (argc == 1) {
        if (!proto_parse_u32(argv[0], hz) || hz < kMinRateHz || hz > kMaxRateHz) {
            ++counters_.bad_args;
            error("bad_argument", "rate must be an integer from 10 to 400 Hz, got ", argv[0]);
            return;
        }
        const ProtoResult r = target_.set_rate(hz);
        if (r != ProtoResult::Ok) {
            result_error(r, "rate");
            return;
        }
    }
    ProtoStatus st;
    target_.status(st);
    // A new rate is reported as accepted; the recorder applies it at its next
    // tick (starting a new session when recording), status shows it then.
    Line l;
    l.s("ok rate").kv("hz", argc == 1 ? hz : st.rate_hz).kv("rec", st.recording ? 1u : 0u);
    emit(l.data(), l.size());
    ++counters_.commands_ok;
}

void Protocol::cmd_stream(char** argv, int argc) {
    if (argc > 1) {
        ++counters_.bad_args;
        error("bad_argument", "too many arguments: stream [on|off|N]");
        return;
    }
    if (argc == 1) {
        uint32_t every = 0;
        if (eq_ci(argv[0], "on")) {
            every = 1;
        } else if (eq_ci(argv[0], "off")) {
            every = 0;
        } else if (!proto_parse_u32(argv[0], every) || every > kMaxStreamEvery) {
            ++counters_.bad_args;
            error("bad_argument", "stream takes on, off or N = every Nth sample (0..1000), got ",
                  argv[0]);
            return;
        }
        if (stream_every_ == 0) stream_have_ = false;  // switched on: start at the latest
        if ((stream_every_ == 0) != (every == 0)) target_.set_streaming(every != 0);
        stream_every_ = every;
    }
    Line l;
    l.s("ok stream").kv("every", stream_every_);
    emit(l.data(), l.size());
    ++counters_.commands_ok;
}

void Protocol::cmd_header() {
    uint32_t session = 0;
    bool recording = false;
    const ProtoResult r = target_.header_begin(session, recording);
    if (r != ProtoResult::Ok) {
        result_error(r, "no session header yet (recorder not started)");
        return;
    }
    job_ = Job::Header;
    job_index_ = 0;
    job_session_ = session;
    job_recording_ = recording;
    ++counters_.commands_ok;
}

void Protocol::step_job() {
    Line l;
    if (job_ == Job::Header) {
        // One `h` line per poll; the ok line after the last one.
        size_t n = 0;
        if (job_index_ <= 0xFFu) {
            l.s("h ");
            n = target_.header_line(static_cast<uint8_t>(job_index_), l.tail(), l.room());
        }
        if (n > l.room()) {  // the target broke its contract: say so, never cut a line
            Line bad;
            bad.s("err io header line ").u(job_index_).s(" longer than the line limit");
            emit(bad.data(), bad.size());
            ++counters_.errors;
            job_ = Job::None;
            return;
        }
        if (n == 0) {
            Line done;
            done.s("ok header").kv("lines", job_index_).kv("rec", job_recording_ ? 1u : 0u)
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
        if (target_.file_at(job_index_, info)) {
            info.name[sizeof(info.name) - 1] = '\0';
            l.s("file ").s(info.name).c(' ').u(info.size);
            ++job_index_;
        } else {
            l.s("ok list").kv("files", job_index_);
            job_ = Job::None;
        }
        emit(l.data(), l.size());
        return;
    }
    // Job::Get
    if (job_offset_ >= job_end_) {
        l.s("ok get").kv("name", job_name_).kv("offset", job_start_)
            .kv("length", job_end_ - job_start_).s(" crc=").hex32(job_crc_);
        emit(l.data(), l.size());
        job_ = Job::None;
        return;
    }
    uint8_t chunk[kChunkBytes];
    uint32_t want = job_end_ - job_offset_;
    if (want > kChunkBytes) want = kChunkBytes;
    uint32_t got = 0;
    const ProtoResult r = target_.read_file(job_name_, job_offset_, chunk, want, got);
    if (r != ProtoResult::Ok || got == 0 || got > want) {
        l.s("err io reading ").s(job_name_).s(" failed at offset ").u(job_offset_);
        if (r == ProtoResult::Ok) l.s(" (file shorter than announced)");
        emit(l.data(), l.size());
        ++counters_.errors;
        job_ = Job::None;
        return;
    }
    const uint32_t crc = crc32(chunk, got);
    job_crc_ = crc32_update(job_crc_, chunk, got);
    l.s("data ").u(job_offset_).c(' ').hex32(crc).c(' ');
    for (uint32_t k = 0; k < got; ++k) l.hex8(chunk[k]);
    emit(l.data(), l.size());
    job_offset_ += got;
    ++counters_.chunks;
}

void Protocol::step_stream() {
    ProtoSample s;
    if (!target_.next_stream_sample(s)) return;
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
    l.s("s ").u(s.seq).c(' ').u(s.t_us);
    for (int k = 0; k < 3; ++k) l.c(' ').i(s.acc[k]);
    for (int k = 0; k < 3; ++k) l.c(' ').i(s.gyro[k]);
    if (s.has_mag) {
        for (int k = 0; k < 3; ++k) l.c(' ').i(s.mag[k]);
    }
    emit(l.data(), l.size());
    ++counters_.stream_lines;
}

}  // namespace dfr
