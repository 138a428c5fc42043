#include "recorder_app.h"

#include <poll.h>
#include <sys/stat.h>
#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>

#include "fd_port.h"
#include "generator.h"
#include "protocol.h"
#include "protocol_recorder.h"

namespace dfr {
namespace native {

namespace {

volatile sig_atomic_t g_stop = 0;
constexpr uint8_t kGyroAddr = 0x6B, kAccelAddr = 0x19, kMagAddr = 0x1E;

}  // namespace

void requestStop() { g_stop = 1; }

Rig::Rig(const Options& o, const RecorderConfig& cfg)
    : card(o.out_dir, clock, o.card_bytes), rec(board.bus, clock, card, card, cfg) {
    board.gyro.setWhoAmI(o.gyro_id);
    if (o.no_mag) board.bus.detach(kMagAddr);
    if (o.stall_ms != 0) {
        card.setPeriodicStall(uint32_t(std::llround(o.stall_every_s * 1e6)), o.stall_ms * 1000u);
    }
    card.failNextErases(o.erase_fail);
    board.mag.setOverflowCode(o.mag_overflow);
    // Only a hung bus costs clock time (Wire's timeout): the replayed rows
    // keep their own times.
    board.bus.attachClock(clock, 375000, false);
}

void Rig::load(const double acc[3], const double gyro[3], const double mag[3]) {
    board.set(acc, gyro, mag);
}

void Rig::tickAt(uint64_t t_us, RowFault fault) {
    if (t_us <= late_until_) {   // inside the last tick's overrun (its end included)
        pending_ = true;
        pending_fault_ = fault;
        return;
    }
    if (pending_) {
        pending_ = false;
        tickNow(late_until_, pending_fault_);
        if (t_us <= late_until_) {
            pending_ = true;
            pending_fault_ = fault;
            return;
        }
    }
    tickNow(t_us, fault);
}

void Rig::tickNow(uint64_t t_us, RowFault fault) {
    clock.set(uint32_t(t_us));
    card.setStuckBusy(fault == RowFault::CardBusy);
    card.setMisoLow(fault == RowFault::MisoLow);
    uint8_t nack = 0;
    if (fault == RowFault::NackGyro) nack = kGyroAddr;
    if (fault == RowFault::NackAccel) nack = kAccelAddr;
    if (fault == RowFault::NackMag) nack = kMagAddr;
    if (nack) board.bus.setNackAlways(nack, true);
    if (fault == RowFault::HangBus) board.bus.setLinesStuck(true);
    if (fault == RowFault::HangMag) board.bus.setHangsBus(kMagAddr, true);
    rec.tickIsr();
    if (nack) board.bus.setNackAlways(nack, false);
    board.bus.setLinesStuck(false);
    board.bus.setHangsBus(kMagAddr, false);
    const uint32_t spent = clock.micros32() - uint32_t(t_us);
    late_until_ = spent != 0 ? t_us + spent : 0;
}

void Rig::finish(uint64_t t_last_us, const RecorderConfig& cfg, uint32_t stall_ms) {
    rec.stop();
    uint64_t t = t_last_us + rec.period_us();
    tickAt(t, RowFault::None);
    rec.poll();
    const uint64_t drain_ms = uint64_t(cfg.flush_interval_ms) + stall_ms + 100;
    for (uint64_t k = 0; k < drain_ms; ++k) {
        t += 1000;
        clock.set(uint32_t(t));
        rec.poll();
    }
}

bool makeDir(const std::string& d, std::string& error) {
    struct stat st;
    if (::stat(d.c_str(), &st) == 0) {
        if (S_ISDIR(st.st_mode)) return true;
        error = d + ": exists and is not a directory";
        return false;
    }
    if (::mkdir(d.c_str(), 0755) != 0) {
        error = d + ": cannot create: " + std::strerror(errno);
        return false;
    }
    return true;
}

RecorderConfig configFor(const Options& o) {
    RecorderConfig cfg;
    cfg.rate_hz = uint16_t(o.rate_hz);
    cfg.mount = o.mount;
    cfg.file_bytes = o.file_bytes;
    cfg.self_timed = false;  // each row / generated sample is one tick at its own time
    cfg.start_on_begin = !o.no_start;
    if (o.watchdog_reset) cfg.reset_reason = ResetReason::Watchdog;
    return cfg;
}



void printSummary(FILE* out, Rig& r, uint64_t rows, uint64_t csv_bytes, double seconds) {
    const RecorderStatus st = r.rec.status();
    const Health& h = st.health;
    std::fprintf(out,
                 "summary rows=%llu ticks=%u samples=%u lost_overflow=%u lost_card=%u "
                 "lost_sensor=%u ring_high_water=%u card=%s sectors_written=%u "
                 "writes_while_busy=%u stalls=%u csv_bytes=%llu seconds=%.6f files=",
                 (unsigned long long)rows, h.ticks, h.samples_queued, h.lost_overflow, h.lost_card,
                 h.lost_sensor, h.ring_high_water, cardStateName(st.card), h.card.sectors_written,
                 r.card.writesWhileBusy(), r.card.stalls(), (unsigned long long)csv_bytes, seconds);
    bool first = true;
    for (const auto& f : r.card.createdFiles()) {
        std::fprintf(out, "%s%s", first ? "" : ",", f.c_str());
        first = false;
    }
    std::fprintf(out, "%s\n", first ? "-" : "");
}

int runReplay(const Options& o, FILE* summary) {
    const RecorderConfig cfg = configFor(o);
    CsvReplay csv;
    std::string error;
    if (!makeDir(o.out_dir, error)) {
        std::fprintf(stderr, "native_recorder: error: %s\n", error.c_str());
        return 1;
    }
    if (!csv.open(o.csv, error)) {
        std::fprintf(stderr, "native_recorder: error: %s\n", error.c_str());
        return 1;
    }
    Rig r(o, cfg);
    r.rec.begin();
    const auto t0 = std::chrono::steady_clock::now();
    ReplayRow row;
    uint64_t rows = 0, t_last = 0;
    bool cut = false;
    for (;;) {
        const CsvReplay::Next n = csv.next(row, error);
        if (n == CsvReplay::Next::Error) {
            std::fprintf(stderr, "native_recorder: error: %s\n", error.c_str());
            return 1;
        }
        if (n == CsvReplay::Next::End) break;
        if (o.power_cut && row.t_us > o.power_cut_at_us) {
            cut = true;
            break;
        }
        r.load(row.acc_mps2, row.gyro_rad_s, row.mag_T);
        r.tickAt(row.t_us, row.fault);
        r.rec.poll();
        t_last = row.t_us;
        ++rows;
    }
    if (o.power_cut && !cut) cut = o.power_cut_at_us <= t_last;
    if (cut) {
        // The main loop kept running until the cut; then nothing more reaches the card.
        r.clock.set(uint32_t(o.power_cut_at_us));
        r.rec.poll();
        r.card.powerCut();
    } else {
        r.finish(t_last, cfg, o.stall_ms);
    }
    if (o.trim) r.card.trimCreated();
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (summary != nullptr) printSummary(summary, r, rows, csv.bytesRead(), secs);
    return 0;
}

int runServe(const Options& o) {
    const RecorderConfig cfg = configFor(o);
    g_stop = 0;
    {
        std::string error;
        if (!makeDir(o.out_dir, error)) {
            std::fprintf(stderr, "native_recorder: error: %s\n", error.c_str());
            return 1;
        }
    }
    int in_fd = 0, out_fd = 1, slave_keep = -1;
    std::string error;
    if (o.pty) {
        int master = -1;
        std::string path;
        if (!FdPort::openPty(master, slave_keep, path, error)) {
            std::fprintf(stderr, "native_recorder: error: %s\n", error.c_str());
            return 1;
        }
        in_fd = out_fd = master;
        std::printf("pty %s\n", path.c_str());
        std::fflush(stdout);
    }
    CsvReplay csv;
    const bool use_csv = !o.csv.empty();
    if (use_csv && !csv.open(o.csv, error)) {
        std::fprintf(stderr, "native_recorder: error: %s\n", error.c_str());
        return 1;
    }
    Rig r(o, cfg);
    r.rec.begin();
    RecorderTarget target(r.rec, r.card, "native");
    FdPort port(in_fd, out_fd);
    Protocol proto(target, port);
    proto.banner();

    const auto wall0 = std::chrono::steady_clock::now();
    const uint64_t limit_us = o.duration_s > 0 ? uint64_t(o.duration_s * 1e6) : UINT64_MAX;
    uint64_t next_tick = 0, rows = 0;
    ReplayRow row;
    bool have_row = false, csv_done = false;
    int rc = 0;
    while (!g_stop) {
        const double wall_s =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
        uint64_t now = uint64_t(wall_s * o.time_scale * 1e6);
        if (now > limit_us) now = limit_us;
        if (use_csv) {
            while (!csv_done) {
                if (!have_row) {
                    const CsvReplay::Next n = csv.next(row, error);
                    if (n == CsvReplay::Next::Error) {
                        std::fprintf(stderr, "native_recorder: error: %s\n", error.c_str());
                        rc = 1;
                        csv_done = true;
                        break;
                    }
                    if (n == CsvReplay::Next::End) {
                        csv_done = true;
                        break;
                    }
                    have_row = true;
                }
                if (row.t_us > now) break;
                r.load(row.acc_mps2, row.gyro_rad_s, row.mag_T);
                r.tickAt(row.t_us, row.fault);
                have_row = false;
                ++rows;
            }
        } else {
            while (next_tick <= now) {
                const Generated g = generateSpin(next_tick, o.spin_rad_s);
                r.load(g.acc_mps2, g.gyro_rad_s, g.mag_T);
                r.tickAt(next_tick, RowFault::None);
                next_tick += r.rec.period_us();
                ++rows;
            }
        }
        if (o.power_cut && now >= o.power_cut_at_us) {
            r.clock.set(uint32_t(o.power_cut_at_us));
            r.rec.poll();
            r.card.powerCut();
            port.drain(200);
            return rc;  // as if the power went: no clean stop
        }
        r.clock.set(uint32_t(now));
        r.rec.poll();
        // Several protocol slices per loop: a file transfer is not limited
        // by the loop's sleep; the port's writer thread sends while they run.
        for (int k = 0; k < 256; ++k) {
            proto.poll();
            if (proto.idle() || port.writeSpace() < Protocol::kOutBuf) break;
        }
        if (!port.pump()) g_stop = 1;
        if (now >= limit_us) break;
        if (port.inputClosed() && proto.idle() && !port.outputPending()) break;
        // Sleep until input or the next tick (at most 2 ms) when there is
        // nothing to do, or until the port has room for the protocol's
        // output when that is what it waits for.
        if (proto.idle()) {
            struct pollfd fds[1] = {{in_fd, POLLIN, 0}};
            ::poll(fds, port.inputClosed() ? 0 : 1, 2);
        } else if (port.writeSpace() < Protocol::kOutBuf) {
            port.waitForRoom(Protocol::kOutBuf, 2);
        }
    }
    r.finish(r.rec.status().t_us, cfg, o.stall_ms);
    for (int k = 0; k < 1000 && !proto.idle(); ++k) {
        proto.poll();
        port.pump();
        // nobody reads (a client left a transfer running): stop here
        if (!port.waitForRoom(Protocol::kOutBuf, 2)) break;
    }
    port.drain(200);
    if (o.trim) r.card.trimCreated();
    if (!o.quiet) printSummary(stderr, r, rows, csv.bytesRead(), 0.0);
    if (slave_keep >= 0) ::close(slave_keep);
    return rc;
}

}  // namespace native
}  // namespace dfr
