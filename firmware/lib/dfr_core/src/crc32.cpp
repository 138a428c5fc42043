#include "crc32.h"

namespace dfr {

namespace {

// One table entry per byte value: the CRC register's step for 8 bits at once
// (1 KB of flash, built by the compiler). The nibble table it replaced (64 B)
// took two dependent table steps per byte; the native recorder spent 45 % of
// a `bget` in it (perf, docs/benchmarks.md "bench_pull").
struct ByteTable {
    uint32_t t[256];
    constexpr ByteTable() : t{} {
        for (uint32_t b = 0; b < 256; ++b) {
            uint32_t c = b;
            for (int k = 0; k < 8; ++k) c = (c & 1u) ? (c >> 1) ^ 0xEDB88320u : c >> 1;
            t[b] = c;
        }
    }
};

constexpr ByteTable kTable{};
static_assert(kTable.t[1] == 0x77073096u && kTable.t[255] == 0x2D02EF8Du,
              "CRC-32 table (reflected 0xEDB88320)");

}  // namespace

uint32_t crc32Update(uint32_t crc, const void* data, size_t n) {
    const uint8_t* p = static_cast<const uint8_t*>(data);
    uint32_t c = ~crc;
    for (size_t i = 0; i < n; ++i) c = (c >> 8) ^ kTable.t[(c ^ p[i]) & 0xFFu];
    return ~c;
}

}  // namespace dfr
