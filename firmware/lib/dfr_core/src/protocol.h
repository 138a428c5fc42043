// The recorder's serial protocol (spec: docs/serial-protocol.md).
//
// Line-based and typable in a terminal. Protocol owns the line parser, a fixed
// output ring and the state of multi-line replies (list, get) and of the live
// stream; it talks to the recorder only through ProtocolTarget and to the wire
// only through SerialPort. poll() does a bounded amount of work per call (at
// most kMaxInputPerPoll received bytes and a few output lines), so calling it
// from the main loop next to the logger never starves the card writer. No
// heap, no exceptions, no printf.
#pragma once

#include <stddef.h>
#include <stdint.h>

#include "file_store.h"
#include "protocol_parser.h"
#include "sampler_rate.h"

namespace dfr {

constexpr uint32_t kProtocolVersion = 1;

// Outcome of a request to the recorder.
enum class ProtoResult : uint8_t {
    Ok,
    NotFound,    // no such file
    Busy,        // e.g. deleting the file being written
    State,       // start while recording, stop while stopped
    OutOfRange,  // argument the recorder refuses (rate it cannot do)
    NoCard,      // card missing or not mounted
    Io,          // card read/delete failed
};

struct ProtoIdentity {
    const char* device = "dfr";
    const char* fw_version = "0.0.0";
    const char* build = "unknown";  // "teensy31", "native"
    uint32_t card_format = 1;
};

// Everything `status` reports. Text fields point at constant strings.
struct ProtoStatus {
    bool recording = false;
    uint32_t session = 0;          // current (or last) session number in the file
    uint32_t rate_hz = 0;          // sampler nominal rate
    uint64_t seq = 0;              // sampler ticks in this session
    uint64_t samples_logged = 0;   // sample lines handed to the card writer
    uint64_t lost_overflow = 0;    // samples lost: ring buffer full
    uint64_t lost_card = 0;        // samples lost: card not writable
    uint64_t lost_sensor = 0;      // samples lost: a sensor failed to read
    uint32_t buf_used = 0;         // ring buffer occupancy now (entries)
    uint32_t buf_hwm = 0;          // its high-water mark (entries)
    uint32_t buf_capacity = 0;     // its size (entries)
    const char* card = "unknown";  // ok, missing, full, error, busy
    const char* file = "";         // file being written, "" if none
    uint64_t file_bytes = 0;       // bytes written to it so far
    const char* gyro = "unknown";  // ok, nack, wrong_id, short_read, config_lost, absent
    const char* accel = "unknown";
    const char* mag = "unknown";
    uint32_t faults = 0;           // fault events since power-up
    uint64_t uptime_us = 0;
};

struct ProtoFileInfo {
    char name[kMaxFileName + 1] = {};  // 8.3, NUL-terminated
    uint32_t size = 0;
};

// One sample for the live stream: raw counts in the sensor frame.
struct ProtoSample {
    uint64_t seq = 0;
    uint64_t t_us = 0;
    int16_t acc[3] = {0, 0, 0};
    int16_t gyro[3] = {0, 0, 0};
    int16_t mag[3] = {0, 0, 0};
    bool has_mag = false;
    uint32_t session = 0;
};

// What the protocol needs from the recorder. The Teensy glue and the native
// recorder implement it over the core (protocol_recorder.h), the protocol
// tests over a fake.
class ProtocolTarget {
public:
    virtual void identity(ProtoIdentity& out) = 0;
    virtual void status(ProtoStatus& out) = 0;
    // Directory listing, one entry per index from 0; false past the end.
    virtual bool fileAt(uint32_t index, ProtoFileInfo& out) = 0;
    virtual ProtoResult fileSize(const char* name, uint32_t& size) = 0;
    // Read up to n bytes at offset; got = bytes read (0 only at the end).
    virtual ProtoResult readFile(const char* name, uint32_t offset, uint8_t* buf, uint32_t n,
                                 uint32_t& got) = 0;
    virtual ProtoResult deleteFile(const char* name) = 0;
    virtual ProtoResult startRecording() = 0;
    virtual ProtoResult stopRecording() = 0;
    virtual ProtoResult setRate(uint32_t hz) = 0;
    // The next sample for `stream`: the oldest not yet given (the last one
    // again when none has come since); false if none yet.
    virtual bool nextStreamSample(ProtoSample& out) = 0;
    // `stream` switched on or off (a target may collect samples only while on).
    virtual void setStreaming(bool on) { (void)on; }
    // `header`: snapshot the card session header (docs/card-format.md) of the
    // current session while recording, else of the one the next start would
    // begin at the current rate. Ok, or State when there is none (yet).
    virtual ProtoResult headerBegin(uint32_t& session, bool& recording) = 0;
    // Line `index` (from 0) of that snapshot, byte for byte as the card gets
    // it with its `*HH` checksum but without the '\n', into out (cap bytes,
    // not NUL-terminated). Returns its length; 0 past the last line.
    virtual size_t headerLine(uint8_t index, char* out, size_t cap) = 0;

protected:
    ~ProtocolTarget() = default;
};

// The byte stream (USB serial, stdin/stdout, a pty).
class SerialPort {
public:
    virtual int readByte() = 0;          // 0..255, or -1 when nothing is waiting
    virtual size_t writeSpace() = 0;     // bytes writeBytes() takes now without blocking
    virtual size_t writeBytes(const uint8_t* p, size_t n) = 0;  // returns bytes taken

protected:
    ~SerialPort() = default;
};

class Protocol {
public:
    static constexpr uint32_t kChunkBytes = 64;       // file bytes per `data` line
    // `bget`: file bytes per binary frame, and the longest frame on the wire
    // (every byte of header, payload and CRC stuffed, plus sync and line end).
    static constexpr uint32_t kBinChunkBytes = 512;   // a card sector: the default frame
    // The largest frame a client may ask for (`bget NAME OFFSET LENGTH FRAME`,
    // announced as `bget_max=` in `id`). A frame larger than a sector goes
    // out a sector per poll (its CRC runs along), so it needs no more RAM.
    // Frames asked for with FRAME have their bytes XOR kBinFlip before the
    // stuffing: card text (ASCII) then needs no escape at all.
    static constexpr uint32_t kBinMaxFrameBytes = 16384;
    static constexpr uint8_t kBinFlip = 0x80;
    static constexpr size_t kBinFrameHeader = 6;      // offset u32 LE, length u16 LE
    // The most one poll adds to the ring for `bget`: a whole 512-byte frame,
    // or one sector of a larger frame with its header or its CRC and line end
    // (every byte stuffed).
    static constexpr size_t kMaxBinFrame = 2 + 2 * (kBinFrameHeader + kBinChunkBytes + 4);
    static constexpr uint8_t kBinSync = 0x02;         // STX: first byte of a frame
    static constexpr uint8_t kBinEscape = 0x1B;       // ESC: the next byte is XOR 0x40
    static constexpr size_t kMaxOutLine = 480;        // longest line we emit, with '\n'
    static constexpr size_t kOutBuf = 2048;           // output ring: > 2 longest lines, > a frame
                                                      // (a power of two: indices wrap by masking)
    static constexpr size_t kMaxInputPerPoll = 64;
    static constexpr uint32_t kMaxStreamEvery = 1000;

    struct Counters {
        uint32_t lines = 0;         // complete lines received
        uint32_t commands_ok = 0;
        uint32_t errors = 0;        // err lines sent (all causes)
        uint32_t garbage = 0;
        uint32_t too_long = 0;
        uint32_t checksum = 0;      // lines whose `*HH` suffix did not match (not executed)
        uint32_t checked = 0;       // lines whose `*HH` suffix matched
        uint32_t unknown = 0;
        uint32_t bad_args = 0;
        uint32_t aborted = 0;       // list/get/header replies stopped by Ctrl-C
        uint32_t overflows = 0;     // replies during which more input came than is held
        uint32_t stream_lines = 0;
        uint32_t stream_skipped = 0;  // samples the stream could not keep up with
        uint32_t chunks = 0;        // data lines and binary frames sent
    };

    Protocol(ProtocolTarget& target, SerialPort& port) : target_(target), port_(port) {}

    // Do a bounded slice of work: flush output, advance list/get/stream,
    // read and handle input. Call it as often as the main loop allows.
    void poll();

    // A one-line greeting (`# dfr ... type help`), e.g. at power-up.
    void banner();

    bool idle() const { return job_ == Job::None && out_used_ == 0 && held_ == 0; }
    const Counters& counters() const { return counters_; }

private:
    enum class Job : uint8_t { None, List, Get, Header };

    // Whether a frame byte is sent as kBinEscape, b ^ 0x40: the line ends, the
    // bytes that cut a line or a reply short (Ctrl-C, Ctrl-U, CAN) and the
    // escape itself, so a frame is one line of non-text (never a command or a
    // reply line, whoever reads it) and a lost byte cannot run into the next.
    static bool binEscaped(uint8_t b) {
        return b == '\n' || b == '\r' || b == 0x03 || b == 0x15 || b == 0x18 || b == kBinEscape;
    }

    class Line;  // output line builder (protocol.cpp)

    void handleLine(char* text);
    void handleGarbage();
    void handleTooLong();
    void handleBadChecksum(uint8_t said, uint8_t actual);
    void stepJob();
    void stepStream();
    void flush();
    bool roomForLines(size_t n) const { return kOutBuf - out_used_ >= n * kMaxOutLine; }
    void emit(const char* text, size_t n);
    void error(const char* code, const char* msg1, const char* arg = nullptr,
               const char* msg2 = nullptr);
    void resultError(ProtoResult r, const char* what);
    void abortJob();
    void holdByte(uint8_t b);
    void dropHeldPartialLine();
    void reportDropped(bool by_ctrl_c);

    void cmdHelp();
    void cmdId();
    void cmdStatus();
    void cmdGet(char** argv, int argc, bool binary);
    void stepGet();
    void stepFrame();
    void putStuffed(const uint8_t* p, size_t n, uint8_t flip);
    void putByte(uint8_t b);
    void endPartialFrame();
    void failRead(ProtoResult r);  // ends the get/bget job with `err io reading ...`
    void cmdDelete(char** argv, int argc);
    void cmdRate(char** argv, int argc);
    void cmdStream(char** argv, int argc);
    void cmdHeader();

    ProtocolTarget& target_;
    SerialPort& port_;
    LineParser parser_;
    Counters counters_;

    uint8_t out_[kOutBuf] = {};
    size_t out_head_ = 0;  // next byte to send
    size_t out_used_ = 0;

    Job job_ = Job::None;
    char job_name_[kMaxFileName + 1] = {};
    uint32_t job_index_ = 0;   // list: next entry; header: next line
    uint32_t job_offset_ = 0;  // get: next byte
    uint32_t job_start_ = 0;
    uint32_t job_end_ = 0;
    uint32_t job_crc_ = 0;
    uint32_t job_session_ = 0;  // header: the session it describes
    bool job_recording_ = false;
    bool job_binary_ = false;   // get: frames (bget) instead of data lines
    uint32_t job_frame_ = 0;    // bget: the largest payload of a frame
    uint8_t job_flip_ = 0;      // bget: XOR applied to frame bytes before stuffing (0 or 0x80)
    uint32_t frame_left_ = 0;   // bget: payload bytes of the frame under way not yet sent
                                // (0: between frames)
    uint32_t frame_crc_ = 0;    // bget: CRC-32 of that frame's header and payload so far

    // Input read during a multi-line reply (so that a Ctrl-C behind it is
    // still seen), parsed when the reply ends. Past kHeldBytes, input is
    // still read (a Ctrl-C must stop the reply) but dropped, the held bytes
    // with it, and one `err overflow` line says so after the reply.
    static constexpr uint8_t kHeldBytes = 64;
    uint8_t held_buf_[kHeldBytes] = {};
    uint8_t held_head_ = 0;
    uint8_t held_ = 0;
    uint32_t dropped_ = 0;        // bytes dropped during this reply
    bool drop_mid_line_ = false;  // the last dropped byte was not a line end
    uint32_t stream_every_ = 0;  // 0 = off
    bool stream_have_ = false;
    uint64_t stream_last_seq_ = 0;
    uint32_t stream_session_ = 0;
    uint32_t line_no_ = 0;
};

// Helpers shared with the tests.
bool protoParseU32(const char* s, uint32_t& out);  // strict decimal, no sign, no overflow
bool protoValidName(const char* s);                // 8.3 upper/lower letters, digits, _ -

}  // namespace dfr
