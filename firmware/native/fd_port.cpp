#include "fd_port.h"

#include <fcntl.h>
#include <poll.h>
#include <pthread.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstring>

namespace dfr {
namespace native {

namespace {

void setBlocking(int fd) {
    const int fl = ::fcntl(fd, F_GETFL);
    if (fl >= 0 && (fl & O_NONBLOCK)) ::fcntl(fd, F_SETFL, fl & ~O_NONBLOCK);
}

}  // namespace

FdPort::FdPort(int in_fd, int out_fd) : in_fd_(in_fd), out_fd_(out_fd) {
    // Blocking fds (the flag is shared by in and out when they are one pty
    // master): the writer thread blocks in write(), reads look first.
    setBlocking(out_fd_);
    if (in_fd_ != out_fd_) setBlocking(in_fd_);
    writer_ = std::thread([this] { writerLoop(); });
}

FdPort::~FdPort() {
    {
        std::lock_guard<std::mutex> lk(mu_);
        stop_ = true;
    }
    cv_.notify_all();
    // Output nobody reads can keep the writer in write() for ever: then it
    // is cancelled there (write() is a cancellation point; it holds no lock).
    // (The serve loop has waited for the output already: drain() there.)
    if (!drain(20)) ::pthread_cancel(writer_.native_handle());
    writer_.join();
}

bool FdPort::openPty(int& master, int& slave_keep, std::string& slave_path, std::string& error) {
    master = ::posix_openpt(O_RDWR | O_NOCTTY);
    if (master < 0 || ::grantpt(master) != 0 || ::unlockpt(master) != 0) {
        error = std::string("cannot create a pseudo-terminal: ") + std::strerror(errno);
        return false;
    }
    const char* name = ::ptsname(master);
    if (name == nullptr) {
        error = "ptsname failed";
        return false;
    }
    slave_path = name;
    slave_keep = ::open(name, O_RDWR | O_NOCTTY);
    if (slave_keep < 0) {
        error = std::string("cannot open ") + name + ": " + std::strerror(errno);
        return false;
    }
    // Raw: no echo, no line editing, no CR/LF translation, 8 bits.
    struct termios t;
    if (::tcgetattr(slave_keep, &t) == 0) {
        ::cfmakeraw(&t);
        ::tcsetattr(slave_keep, TCSANOW, &t);
    }
    return true;
}

int FdPort::readByte() {
    if (in_pos_ >= in_len_) {
        if (in_eof_ || in_dry_) return -1;
        struct pollfd pfd = {in_fd_, POLLIN, 0};
        if (::poll(&pfd, 1, 0) <= 0) {
            in_dry_ = true;
            return -1;
        }
        const ssize_t k = ::read(in_fd_, in_, sizeof(in_));
        if (k == 0) {
            in_eof_ = true;
            return -1;
        }
        if (k < 0) {
            // EIO on a pty master: no client yet.
            if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR && errno != EIO) {
                in_eof_ = true;
            }
            in_dry_ = true;
            return -1;
        }
        in_len_ = size_t(k);
        in_pos_ = 0;
        bytes_in_ += uint64_t(k);
    }
    return in_[in_pos_++];
}

size_t FdPort::writeSpace() {
    std::lock_guard<std::mutex> lk(mu_);
    return kOut - out_len_;
}

size_t FdPort::writeBytes(const uint8_t* p, size_t n) {
    {
        std::lock_guard<std::mutex> lk(mu_);
        if (failed_) return n;  // the fd is gone: nothing to keep it for
        if (n > kOut - out_len_) n = kOut - out_len_;
        const size_t tail = (out_head_ + out_len_) % kOut;
        const size_t first = n < kOut - tail ? n : kOut - tail;
        std::memcpy(out_ + tail, p, first);
        std::memcpy(out_, p + first, n - first);
        // The writer waits only on an empty buffer: wake it only then (a
        // wake-up is a system call and a context switch).
        if (out_len_ != 0) {
            out_len_ += n;
            return n;
        }
        out_len_ = n;
    }
    cv_.notify_all();
    return n;
}

void FdPort::writerLoop() {
    std::unique_lock<std::mutex> lk(mu_);
    for (;;) {
        cv_.wait(lk, [this] { return stop_ || out_len_ > 0; });
        if (out_len_ == 0) return;  // stopped, everything written
        const size_t run = out_len_ < kOut - out_head_ ? out_len_ : kOut - out_head_;
        const uint8_t* p = out_ + out_head_;
        lk.unlock();
        const ssize_t k = ::write(out_fd_, p, run);
        const int err = errno;
        if (k < 0 && (err == EAGAIN || err == EWOULDBLOCK)) {
            struct pollfd pfd = {out_fd_, POLLOUT, 0};  // someone set O_NONBLOCK again
            ::poll(&pfd, 1, 10);
        }
        lk.lock();
        if (k < 0) {
            if (err == EINTR || err == EAGAIN || err == EWOULDBLOCK) continue;
            failed_ = true;
            out_len_ = 0;
            cv_.notify_all();
            return;
        }
        out_head_ = (out_head_ + size_t(k)) % kOut;
        out_len_ -= size_t(k);
        bytes_out_ += uint64_t(k);
        cv_.notify_all();
    }
}

bool FdPort::pump() {
    in_dry_ = false;
    std::lock_guard<std::mutex> lk(mu_);
    return !failed_;
}

bool FdPort::waitForRoom(size_t n, int timeout_ms) {
    std::unique_lock<std::mutex> lk(mu_);
    if (n > kOut) n = kOut;
    return cv_.wait_for(lk, std::chrono::milliseconds(timeout_ms),
                        [&] { return failed_ || kOut - out_len_ >= n; });
}

bool FdPort::drain(int timeout_ms) { return waitForRoom(kOut, timeout_ms); }

bool FdPort::outputPending() {
    std::lock_guard<std::mutex> lk(mu_);
    return out_len_ > 0;
}

uint64_t FdPort::bytesOut() {
    std::lock_guard<std::mutex> lk(mu_);
    return bytes_out_;
}

}  // namespace native
}  // namespace dfr
