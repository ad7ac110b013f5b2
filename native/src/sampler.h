// Low-discrepancy samples: Owen-scrambled, index-shuffled Sobol (0,2)-sequence
// points, one independent 2D pair per dimension pair (padding, as in Burley
// 2020 "Practical Hash-based Owen Scrambling"). Every sample is a pure function
// of (seed, sample index, dimension), so results do not depend on which thread
// draws them.
#pragma once
#include <cstdint>

namespace appm {

inline uint32_t reverse_bits(uint32_t x) {
    x = (x << 16) | (x >> 16);
    x = ((x & 0x00ff00ffu) << 8) | ((x & 0xff00ff00u) >> 8);
    x = ((x & 0x0f0f0f0fu) << 4) | ((x & 0xf0f0f0f0u) >> 4);
    x = ((x & 0x33333333u) << 2) | ((x & 0xccccccccu) >> 2);
    x = ((x & 0x55555555u) << 1) | ((x & 0xaaaaaaaau) >> 1);
    return x;
}

// 64-bit finaliser (splitmix64): turns structured keys into seeds.
inline uint64_t mix64(uint64_t z) {
    z += 0x9e3779b97f4a7c15ull;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
}

// Nested uniform scramble of the bits of x (Laine-Karras style hash on the
// reversed bits: each bit is flipped by a function of the higher bits only).
inline uint32_t owen_scramble(uint32_t x, uint32_t seed) {
    x = reverse_bits(x);
    x += seed;
    x ^= x * 0x6c50b47cu;
    x ^= x * 0xb82f1e52u;
    x ^= x * 0xc7afe638u;
    x ^= x * 0x8d22f6e6u;
    return reverse_bits(x);
}

// First two Sobol dimensions: van der Corput, and the Pascal-matrix dimension.
inline uint32_t sobol_dimension0(uint32_t i) { return reverse_bits(i); }
// The second dimension multiplies the index bits by the Pascal matrix mod 2.
// Generator columns v_0 = 2^31, v_{j+1} = v_j ^ (v_j >> 1); applied a byte at
// a time through tables, since shuffled indices use all 32 bits.
struct SobolDimension1Tables {
    uint32_t byte_table[4][256];
    SobolDimension1Tables() {
        uint32_t column[32];
        column[0] = 1u << 31;
        for (int j = 1; j < 32; ++j) column[j] = column[j - 1] ^ (column[j - 1] >> 1);
        for (int b = 0; b < 4; ++b)
            for (uint32_t x = 0; x < 256; ++x) {
                uint32_t r = 0;
                for (int k = 0; k < 8; ++k)
                    if (x & (1u << k)) r ^= column[8 * b + k];
                byte_table[b][x] = r;
            }
    }
};
inline uint32_t sobol_dimension1(uint32_t i) {
    static const SobolDimension1Tables tables;
    return tables.byte_table[0][i & 0xff] ^ tables.byte_table[1][(i >> 8) & 0xff] ^
           tables.byte_table[2][(i >> 16) & 0xff] ^ tables.byte_table[3][i >> 24];
}

inline float to_unit_float(uint32_t x) {
    // 24 high bits: exactly representable, strictly below 1.
    return static_cast<float>(x >> 8) * 0x1p-24f;
}

struct Sample2 {
    float u, v;
};

// A stream of samples for one path: sample index `index` of the sequence
// identified by `seed`. next2() draws the next stratified dimension pair (for
// positions and directions, where stratification pays); next1() draws a plain
// hashed uniform number (for Russian roulette and discrete choices, where it
// does not, at a fraction of the cost).
class SampleStream {
public:
    SampleStream(uint64_t seed, uint64_t index)
        : seed_(mix64(seed ^ mix64(index >> 32))),
          index_(static_cast<uint32_t>(index)),
          hashed_(mix64(seed_ ^ (0xbf58476d1ce4e5b9ull * index))) {}

    Sample2 next2() {
        uint64_t h = mix64(seed_ + 0x632be59bd9b4e019ull * (++dimension_pair_));
        uint32_t shuffled = owen_scramble(index_, static_cast<uint32_t>(h));
        uint32_t a = owen_scramble(sobol_dimension0(shuffled), static_cast<uint32_t>(h >> 32));
        uint32_t b = owen_scramble(sobol_dimension1(shuffled), static_cast<uint32_t>((h * 0xd1342543de82ef95ull) >> 32));
        return {to_unit_float(a), to_unit_float(b)};
    }
    float next1() {
        hashed_ = mix64(hashed_);
        return to_unit_float(static_cast<uint32_t>(hashed_ >> 32));
    }

private:
    uint64_t seed_;
    uint32_t index_;
    uint64_t hashed_;  // state of the hashed stream
    uint32_t dimension_pair_ = 0;
};

}  // namespace appm
