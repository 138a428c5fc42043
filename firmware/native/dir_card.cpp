#include "dir_card.h"

#include <dirent.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

#include "protocol.h"  // proto_valid_name: the same 8.3 rule as the serial link

namespace dfr {
namespace native {

namespace {

bool pwriteAll(int fd, const uint8_t* p, size_t n, off_t off) {
    while (n > 0) {
        const ssize_t k = ::pwrite(fd, p, n, off);
        if (k < 0) {
            if (errno == EINTR) continue;
            return false;
        }
        p += k;
        n -= size_t(k);
        off += k;
    }
    return true;
}

std::string upper(const char* s) {
    std::string r(s);
    for (auto& c : r) {
        if (c >= 'a' && c <= 'z') c = char(c - 'a' + 'A');
    }
    return r;
}

}  // namespace

DirCard::DirCard(std::string dir, Clock& clock, uint64_t card_bytes)
    : dir_(std::move(dir)), clock_(clock), card_bytes_(card_bytes) {}

DirCard::~DirCard() {
    closeRead();
    for (auto& r : regions_) {
        if (r.fd >= 0) ::close(r.fd);
    }
}

std::string DirCard::path(const char* name) const { return dir_ + "/" + upper(name); }

// ---- BlockDevice ---------------------------------------------------------

void DirCard::setPeriodicStall(uint32_t every_us, uint32_t stall_us) {
    stall_every_us_ = every_us;
    stall_us_ = stall_us;
    stall_started_ = false;
}

bool DirCard::isBusy() {
    if (stuck_ || miso_low_) return true;
    const uint32_t now = clock_.micros32();
    if (stall_every_us_ != 0 && stall_us_ != 0) {
        if (!stall_started_) {
            stall_started_ = true;
            next_stall_ = now + stall_every_us_;
        }
        while (timeReached(now, next_stall_)) {
            busy_ = true;
            busy_until_ = next_stall_ + stall_us_;
            next_stall_ += stall_every_us_;
            ++stalls_;
        }
    }
    if (busy_ && timeReached(now, busy_until_)) busy_ = false;
    return busy_;
}

uint32_t DirCard::sectorCount() {
    const uint64_t n = card_bytes_ / kSectorSize;
    return n > 0xFFFFFFFFull ? 0xFFFFFFFFu : uint32_t(n);
}

DirCard::Region* DirCard::regionOf(uint32_t sector) {
    for (auto& r : regions_) {
        if (sector >= r.first && sector - r.first < r.count) return &r;
    }
    return nullptr;
}

bool DirCard::readSector(uint32_t sector, uint8_t* dst) { return readSectors(sector, dst, 1); }

bool DirCard::readSectors(uint32_t sector, uint8_t* dst, size_t ns) {
    for (size_t i = 0; i < ns; ++i) {
        uint8_t* d = dst + i * kSectorSize;
        std::memset(d, 0, kSectorSize);
        Region* r = regionOf(sector + uint32_t(i));
        if (r == nullptr || r->fd < 0) continue;  // never written: blank
        const off_t off = off_t(sector + i - r->first) * off_t(kSectorSize);
        if (::pread(r->fd, d, kSectorSize, off) < 0) return false;
    }
    return true;
}

bool DirCard::syncDevice() { return true; }

bool DirCard::writeSector(uint32_t sector, const uint8_t* src) { return writeSectors(sector, src, 1); }

bool DirCard::writeSectors(uint32_t sector, const uint8_t* src, size_t ns) {
    dropReadAhead();
    if (isBusy()) ++writes_while_busy_;  // the logger must never do this
    if (stuck_ || miso_low_) return false;   // SdFat's write timeout
    ++writes_;
    if (cut_) return true;  // power cut: nothing reaches the medium
    for (size_t i = 0; i < ns; ++i) {
        Region* r = regionOf(sector + uint32_t(i));
        if (r == nullptr || r->fd < 0) return false;  // outside any file: a logger bug
        const off_t off = off_t(sector + i - r->first) * off_t(kSectorSize);
        if (!pwriteAll(r->fd, src + i * kSectorSize, kSectorSize, off)) return false;
    }
    return true;
}

// ---- FileStore -----------------------------------------------------------

Status DirCard::begin() {
    if (stuck_ || miso_low_) return Status::Missing;
    struct stat st;
    if (::stat(dir_.c_str(), &st) != 0 || !S_ISDIR(st.st_mode)) return Status::Missing;
    rescan();
    return Status::Ok;
}

void DirCard::rescan() {
    listing_.clear();
    DIR* d = ::opendir(dir_.c_str());
    if (d == nullptr) return;
    while (struct dirent* e = ::readdir(d)) {
        const char* n = e->d_name;
        if (std::strlen(n) > kMaxFileName || !protoValidName(n)) continue;
        if (upper(n) != n) continue;  // the card holds upper-case 8.3 names only
        struct stat st;
        if (::stat(path(n).c_str(), &st) != 0 || !S_ISREG(st.st_mode)) continue;
        FileInfo fi{};
        std::memcpy(fi.name, n, std::strlen(n) + 1);  // length checked above
        fi.size_bytes = st.st_size > 0xFFFFFFFF ? 0xFFFFFFFFu : uint32_t(st.st_size);
        listing_.push_back(fi);
    }
    ::closedir(d);
    std::sort(listing_.begin(), listing_.end(),
              [](const FileInfo& a, const FileInfo& b) { return std::strcmp(a.name, b.name) < 0; });
}

bool DirCard::fileAt(uint16_t index, FileInfo& out) {
    if (index == 0) rescan();  // a listing starts at 0: take a fresh snapshot
    if (index >= listing_.size()) return false;
    out = listing_[index];
    return true;
}

Status DirCard::openRead(const char* name, uint32_t& size_bytes) {
    closeRead();
    if (!protoValidName(name)) return Status::NotFound;
    const int fd = ::open(path(name).c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) return errno == ENOENT ? Status::NotFound : Status::WriteError;
    struct stat st;
    if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
        ::close(fd);
        return Status::NotFound;
    }
    read_fd_ = fd;
    read_size_ = st.st_size > 0xFFFFFFFF ? 0xFFFFFFFFu : uint32_t(st.st_size);
    size_bytes = read_size_;
    return Status::Ok;
}

int32_t DirCard::readAt(uint32_t offset, uint8_t* dst, uint32_t len) {
    if (read_fd_ < 0) return -1;
    if (len > 0x7FFFFFFFu) len = 0x7FFFFFFFu;
    const auto now = std::chrono::steady_clock::now();
    if (ahead_len_ != 0 && now - ahead_at_ > std::chrono::milliseconds(10)) dropReadAhead();
    if (len <= kReadAhead && !(offset >= ahead_off_ && offset - ahead_off_ < ahead_len_ &&
                               ahead_len_ - (offset - ahead_off_) >= len)) {
        ahead_.resize(kReadAhead);
        const ssize_t k = ::pread(read_fd_, ahead_.data(), kReadAhead, off_t(offset));
        if (k < 0) {
            dropReadAhead();
            return -1;
        }
        ahead_off_ = offset;
        ahead_len_ = uint32_t(k);
        ahead_at_ = now;
    }
    if (len <= kReadAhead) {
        const uint32_t at = offset - ahead_off_;
        const uint32_t n = ahead_len_ - at < len ? ahead_len_ - at : len;
        std::memcpy(dst, ahead_.data() + at, n);
        return int32_t(n);
    }
    const ssize_t k = ::pread(read_fd_, dst, len, off_t(offset));
    return k < 0 ? -1 : int32_t(k);
}

void DirCard::closeRead() {
    dropReadAhead();
    if (read_fd_ >= 0) ::close(read_fd_);
    read_fd_ = -1;
}

Status DirCard::remove(const char* name) {
    dropReadAhead();
    if (!protoValidName(name)) return Status::NotFound;
    const std::string p = path(name);
    if (::unlink(p.c_str()) != 0) return errno == ENOENT ? Status::NotFound : Status::WriteError;
    for (auto& r : regions_) {
        if (r.name == upper(name) && r.fd >= 0) {
            ::close(r.fd);
            r.fd = -1;  // its sectors stay allocated (as on FAT until reformatted)
        }
    }
    return Status::Ok;
}

Status DirCard::createContiguous(const char* name, uint32_t bytes, SectorRegion& out) {
    dropReadAhead();
    struct stat st;
    if (::stat(dir_.c_str(), &st) != 0) return Status::Missing;
    if (!protoValidName(name)) return Status::BadArg;
    const uint32_t sectors = uint32_t((uint64_t(bytes) + kSectorSize - 1) / kSectorSize);
    if (sectors == 0) return Status::BadArg;
    if (uint64_t(next_free_) + sectors > sectorCount()) return Status::Full;
    const std::string p = path(name);
    const int fd = ::open(p.c_str(), O_RDWR | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
    if (fd < 0) return Status::WriteError;
    if (::ftruncate(fd, off_t(sectors) * off_t(kSectorSize)) != 0) {
        ::close(fd);
        ::unlink(p.c_str());
        return Status::Full;
    }
    if (fail_erases_ > 0) {   // the erase failed: the file goes again
        --fail_erases_;
        ::close(fd);
        ::unlink(p.c_str());
        return Status::WriteError;
    }
    Region r;
    r.name = upper(name);
    r.first = next_free_;
    r.count = sectors;
    r.fd = fd;
    regions_.push_back(r);
    next_free_ += sectors;
    out.first_sector = r.first;
    out.sector_count = r.count;
    return Status::Ok;
}

std::vector<std::string> DirCard::createdFiles() const {
    std::vector<std::string> v;
    for (const auto& r : regions_) {
        if (r.fd >= 0) v.push_back(r.name);
    }
    return v;
}

void DirCard::trimCreated() {
    dropReadAhead();
    for (auto& r : regions_) {
        if (r.fd < 0) continue;
        struct stat st;
        if (::fstat(r.fd, &st) != 0) continue;
        // Skip the holes of the sparse pre-allocation: the data ends at the
        // end of the last data extent (or at the file size if the file
        // system cannot tell).
        off_t end = st.st_size;
        {
            off_t pos = 0, last = -1;
            for (;;) {
                const off_t d = ::lseek(r.fd, pos, SEEK_DATA);
                if (d < 0) break;
                const off_t h = ::lseek(r.fd, d, SEEK_HOLE);
                if (h < 0) break;
                last = h;
                pos = h;
            }
            if (last >= 0 && last < end) end = last;
            if (last < 0 && errno == ENXIO) end = 0;  // no data at all
        }
        uint8_t buf[4096];
        while (end > 0) {
            const off_t start = end > off_t(sizeof(buf)) ? end - off_t(sizeof(buf)) : 0;
            const ssize_t k = ::pread(r.fd, buf, size_t(end - start), start);
            if (k <= 0) break;
            ssize_t i = k;
            while (i > 0 && buf[i - 1] == 0) --i;
            if (i > 0) {
                end = start + i;
                break;
            }
            end = start;
        }
        if (::ftruncate(r.fd, end) != 0) {
            // leave the file as it is; the caller reports sizes from disk
        }
    }
}

}  // namespace native
}  // namespace dfr
