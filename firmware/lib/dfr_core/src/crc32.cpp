#include "crc32.h"

namespace dfr {

namespace {

// Slice-by-4: t[0] is the CRC register's step for one byte; t[k][b] is the
// step of byte b followed by k zero bytes, so four table reads (independent
// of each other) advance the register by four bytes at once. 4 KB of flash,
// built by the compiler. The nibble table it replaced (64 B, two dependent
// steps per byte) took 45 % of the native recorder's CPU during a `bget`, a
// byte-wide table (1 KB) still 45 % (the CRC runs twice per byte: frame and
// transfer; perf, docs/benchmarks.md "bench_pull").
struct SliceTables {
    uint32_t t[4][256];
    constexpr SliceTables() : t{} {
        for (uint32_t b = 0; b < 256; ++b) {
            uint32_t c = b;
            for (int k = 0; k < 8; ++k) c = (c & 1u) ? (c >> 1) ^ 0xEDB88320u : c >> 1;
            t[0][b] = c;
        }
        for (int k = 1; k < 4; ++k) {
            for (uint32_t b = 0; b < 256; ++b) {
                t[k][b] = (t[k - 1][b] >> 8) ^ t[0][t[k - 1][b] & 0xFFu];
            }
        }
    }
};

constexpr SliceTables kTables{};
static_assert(kTables.t[0][1] == 0x77073096u && kTables.t[0][255] == 0x2D02EF8Du,
              "CRC-32 table (reflected 0xEDB88320)");

}  // namespace

uint32_t crc32Update(uint32_t crc, const void* data, size_t n) {
    const uint8_t* p = static_cast<const uint8_t*>(data);
    uint32_t c = ~crc;
    for (; n >= 4; n -= 4, p += 4) {
        c ^= uint32_t(p[0]) | (uint32_t(p[1]) << 8) | (uint32_t(p[2]) << 16) |
             (uint32_t(p[3]) << 24);
        c = kTables.t[3][c & 0xFFu] ^ kTables.t[2][(c >> 8) & 0xFFu] ^
            kTables.t[1][(c >> 16) & 0xFFu] ^ kTables.t[0][c >> 24];
    }
    for (; n > 0; --n, ++p) c = (c >> 8) ^ kTables.t[0][(c ^ *p) & 0xFFu];
    return ~c;
}

}  // namespace dfr
