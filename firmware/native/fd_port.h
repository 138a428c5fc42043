// SerialPort over file descriptors: stdin/stdout, or the master side of a
// pseudo-terminal. Reads never block (the fd is polled first). Output goes
// through a 64 KB buffer so that writeSpace() is exact (the protocol then
// applies back-pressure); a writer thread moves it to the fd with blocking
// write()s. Why a thread: on a pty, a writer that blocks inside write()
// moved 1.5-3x the bytes per second of one that writes non-blocking and
// waits in poll() for POLLOUT (measured side by side, docs/benchmarks.md
// "bench_pull"), and the main loop must never block (it runs the sampler).
#pragma once

#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <mutex>
#include <string>
#include <thread>

#include "protocol.h"

namespace dfr {
namespace native {

class FdPort : public SerialPort {
public:
    FdPort(int in_fd, int out_fd);
    ~FdPort();
    FdPort(const FdPort&) = delete;
    FdPort& operator=(const FdPort&) = delete;

    // Creates a pty, puts its slave side in raw mode and keeps it open (so
    // the master never sees EIO when a client closes). Returns false and an
    // error text on failure.
    static bool openPty(int& master, int& slave_keep, std::string& slave_path, std::string& error);

    int readByte() override;
    size_t writeSpace() override;
    size_t writeBytes(const uint8_t* p, size_t n) override;

    // False once the output fd is gone (a write failed). Also lets the next
    // readByte() look at the fd again after it found nothing (until then
    // readByte() returns -1 without a system call: the protocol asks for
    // input once per slice, so a Ctrl-C waits at most one batch of slices).
    bool pump();
    // Wait up to timeout_ms until at least n bytes of output fit; whether they do.
    bool waitForRoom(size_t n, int timeout_ms);
    // Wait up to timeout_ms until every buffered byte is written; whether it is.
    bool drain(int timeout_ms);
    bool inputClosed() const { return in_eof_; }
    bool outputPending();
    uint64_t bytesIn() const { return bytes_in_; }
    uint64_t bytesOut();

private:
    void writerLoop();

    int in_fd_, out_fd_;
    uint8_t in_[512];
    size_t in_len_ = 0, in_pos_ = 0;
    bool in_eof_ = false;
    bool in_dry_ = false;  // the last look found nothing; not asked again before pump()
    uint64_t bytes_in_ = 0;

    // Output ring, shared with the writer thread (guarded by mu_).
    static constexpr size_t kOut = 65536;
    uint8_t out_[kOut];
    size_t out_head_ = 0;  // first byte not yet written
    size_t out_len_ = 0;
    bool failed_ = false;  // a write failed: the fd is gone
    bool stop_ = false;
    uint64_t bytes_out_ = 0;
    std::mutex mu_;
    std::condition_variable cv_;  // output added, written, or stop
    std::thread writer_;
};

}  // namespace native
}  // namespace dfr
