// The native recorder's card: a host directory playing the SD card.
//
// It is both the FileStore (directory listing, reads, deletes, creating a
// pre-allocated file) and the BlockDevice the logger writes raw sectors to.
// Each file created in this run owns a run of consecutive sectors of a
// virtual card (allocated one after the other, like a fresh FAT card); a
// sector write lands at the matching offset of that file. Pre-allocation is
// ftruncate: the file reads as NUL bytes (blank space, docs/card-format.md)
// and costs no disk space until written.
//
// Card behaviour for tests: periodic busy stalls (wear levelling), a power
// cut (nothing reaches the files any more), a card size (Full).
#pragma once

#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

#include "block_device.h"
#include "clock.h"
#include "file_store.h"

namespace dfr {
namespace native {

class DirCard : public BlockDevice, public FileStore {
public:
    DirCard(std::string dir, Clock& clock, uint64_t card_bytes);
    ~DirCard();
    DirCard(const DirCard&) = delete;
    DirCard& operator=(const DirCard&) = delete;

    // BlockDevice
    bool isBusy() override;
    bool readSector(uint32_t sector, uint8_t* dst) override;
    bool readSectors(uint32_t sector, uint8_t* dst, size_t ns) override;
    uint32_t sectorCount() override;
    bool syncDevice() override;
    bool writeSector(uint32_t sector, const uint8_t* src) override;
    bool writeSectors(uint32_t sector, const uint8_t* src, size_t ns) override;

    // FileStore
    Status begin() override;
    bool fileAt(uint16_t index, FileInfo& out) override;
    Status openRead(const char* name, uint32_t& size_bytes) override;
    int32_t readAt(uint32_t offset, uint8_t* dst, uint32_t len) override;
    void closeRead() override;
    Status remove(const char* name) override;
    Status createContiguous(const char* name, uint32_t bytes, SectorRegion& out) override;

    // Card behaviour. Every `every_us` of clock time the card is busy for
    // `stall_us` (the first stall at every_us after the first isBusy call).
    void setPeriodicStall(uint32_t every_us, uint32_t stall_us);
    void powerCut() { cut_ = true; }
    // A card that never finishes programming (busy forever) / one pulled out
    // while MISO floats low: isBusy() stays true, writes fail, a mount fails.
    void setStuckBusy(bool on) { stuck_ = on; }
    void setMisoLow(bool on) { miso_low_ = on; }
    // The next `n` file creations fail in their erase: the file is removed
    // again and createContiguous() returns WriteError (as the Teensy glue).
    void failNextErases(uint32_t n) { fail_erases_ = n; }

    // Inspection.
    const std::string& dir() const { return dir_; }
    uint32_t writes() const { return writes_; }
    uint32_t writesWhileBusy() const { return writes_while_busy_; }
    uint32_t stalls() const { return stalls_; }
    std::vector<std::string> createdFiles() const;
    // Truncate trailing blank (NUL) bytes of the files created in this run.
    void trimCreated();

private:
    struct Region {
        std::string name;
        uint32_t first = 0, count = 0;
        int fd = -1;
    };
    Region* regionOf(uint32_t sector);
    std::string path(const char* name) const;
    void rescan();

    std::string dir_;
    Clock& clock_;
    uint64_t card_bytes_;
    std::vector<Region> regions_;
    uint32_t next_free_ = 0;
    int read_fd_ = -1;
    uint32_t read_size_ = 0;
    // Read-ahead for readAt(): the protocol reads a sector at a time, the
    // native recorder then made a pread() per 512 bytes (a third of its CPU
    // in a `bget`). Dropped on every write, open, delete or truncation of
    // the card, and after 10 ms (files edited from outside).
    static constexpr uint32_t kReadAhead = 65536;
    std::vector<uint8_t> ahead_;
    uint32_t ahead_off_ = 0, ahead_len_ = 0;
    std::chrono::steady_clock::time_point ahead_at_{};
    void dropReadAhead() { ahead_len_ = 0; }
    std::vector<FileInfo> listing_;
    bool cut_ = false;
    bool stuck_ = false, miso_low_ = false;
    uint32_t fail_erases_ = 0;
    uint32_t stall_every_us_ = 0, stall_us_ = 0;
    bool stall_started_ = false;
    uint32_t next_stall_ = 0, busy_until_ = 0;
    bool busy_ = false;
    uint32_t writes_ = 0, writes_while_busy_ = 0, stalls_ = 0;
};

}  // namespace native
}  // namespace dfr
