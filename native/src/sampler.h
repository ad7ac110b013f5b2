// Low-discrepancy samples: Owen-scrambled, index-shuffled Sobol points, each
// draw its own independently shuffled point (padding, as in Burley 2020
// "Practical Hash-based Owen Scrambling"): a 2D pair (next2), or a 3D or 5D
// point where coordinates must be stratified together (a light sample's
// choice and position; a camera ray's jitter with the first light sample
// where it lands). Every sample is a pure function of (seed, sample index,
// draw), so results do not depend on which thread draws them.
#pragma once
#include <cstdint>

namespace appm {

inline uint32_t reverse_bits(uint32_t x) {
    x = __builtin_bswap32(x);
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

// Nested uniform scramble on bit-reversed values (Laine-Karras style hash:
// each bit is flipped by a function of the bits below it, which are the
// higher bits of the unreversed value).
inline uint32_t laine_karras_permutation(uint32_t x, uint32_t seed) {
    x += seed;
    x ^= x * 0x6c50b47cu;
    x ^= x * 0xb82f1e52u;
    x ^= x * 0xc7afe638u;
    x ^= x * 0x8d22f6e6u;
    return x;
}

// Nested uniform (Owen) scramble of the bits of x.
inline uint32_t owen_scramble(uint32_t x, uint32_t seed) {
    return reverse_bits(laine_karras_permutation(reverse_bits(x), seed));
}

// First two Sobol dimensions: van der Corput, and the Pascal-matrix dimension.
inline uint32_t sobol_dimension0(uint32_t i) { return reverse_bits(i); }
// The second dimension multiplies the index bits by the Pascal matrix mod 2.
// Generator columns v_0 = 2^31, v_{j+1} = v_j ^ (v_j >> 1); applied a byte at
// a time through tables, since shuffled indices use all 32 bits. The tables
// also hold the bit-reversed columns (the product is linear, so reversing the
// columns reverses the result), which the scrambler consumes directly.
struct SobolDimension1Tables {
    uint32_t byte_table[4][256];
    uint32_t reversed_byte_table[4][256];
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
                reversed_byte_table[b][x] = reverse_bits(r);
            }
    }
    static const SobolDimension1Tables& get() {
        static const SobolDimension1Tables tables;
        return tables;
    }
};
inline uint32_t sobol_dimension1(uint32_t i, bool reversed = false) {
    const auto& t = reversed ? SobolDimension1Tables::get().reversed_byte_table : SobolDimension1Tables::get().byte_table;
    return t[0][i & 0xff] ^ t[1][(i >> 8) & 0xff] ^ t[2][(i >> 16) & 0xff] ^ t[3][i >> 24];
}

// Sobol dimensions 2, 3 and 4 (counting from 0) from their primitive
// polynomials and initial direction numbers (Joe and Kuo's table: s = 2, a = 1,
// m = 1, 3; s = 3, a = 1, m = 1, 3, 1; s = 3, a = 2, m = 1, 1, 1), with the
// recurrence m_k = 2 a_1 m_(k-1) ^ ... ^ 2^(s-1) a_(s-1) m_(k-s+1) ^ 2^s m_(k-s)
// ^ m_(k-s); column k is m_k / 2^k. Byte tables as above.
struct SobolHigherDimensionTables {
    static constexpr int kDimensions = 3;  // dimensions 2, 3, 4
    uint32_t byte_table[kDimensions][4][256];
    SobolHigherDimensionTables() {
        const int degree[kDimensions] = {2, 3, 3};
        const uint32_t coefficients[kDimensions] = {1, 1, 2};  // a: the polynomial's inner coefficients as bits
        const uint32_t initial[kDimensions][3] = {{1, 3, 0}, {1, 3, 1}, {1, 1, 1}};
        for (int d = 0; d < kDimensions; ++d) {
            const int sd = degree[d];
            uint32_t m[33] = {};
            for (int k = 1; k <= sd; ++k) m[k] = initial[d][k - 1];
            for (int k = sd + 1; k <= 32; ++k) {
                uint32_t value = m[k - sd] ^ (m[k - sd] << sd);
                for (int j = 1; j < sd; ++j)
                    if ((coefficients[d] >> (sd - 1 - j)) & 1u) value ^= m[k - j] << j;
                m[k] = value;
            }
            uint32_t column[32];
            for (int k = 1; k <= 32; ++k) column[k - 1] = m[k] << (32 - k);
            for (int b = 0; b < 4; ++b)
                for (uint32_t x = 0; x < 256; ++x) {
                    uint32_t r = 0;
                    for (int j = 0; j < 8; ++j)
                        if (x & (1u << j)) r ^= column[8 * b + j];
                    byte_table[d][b][x] = r;
                }
        }
    }
    static const SobolHigherDimensionTables& get() {
        static const SobolHigherDimensionTables tables;
        return tables;
    }
};
// Sobol dimension 2, 3 or 4 of index i.
inline uint32_t sobol_dimension(int dimension, uint32_t i) {
    const auto& t = SobolHigherDimensionTables::get().byte_table[dimension - 2];
    return t[0][i & 0xff] ^ t[1][(i >> 8) & 0xff] ^ t[2][(i >> 16) & 0xff] ^ t[3][i >> 24];
}

inline float to_unit_float(uint32_t x) {
    // 24 high bits: exactly representable, strictly below 1.
    return static_cast<float>(x >> 8) * 0x1p-24f;
}

struct Sample2 {
    float u, v;
};

// Three coordinates of one stratified point: u, v a position, w a choice
// made with it (any slice of w keeps u, v stratified).
struct Sample3 {
    float u, v;
    double w;  // 53 bits: a light tree spends bits at every level
};

// The first five coordinates of one stratified point: a camera ray's jitter,
// and the first light sample at the point it sees (its point and its choice).
struct Sample5 {
    Sample2 jitter;
    Sample3 light;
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
          reversed_index_(reverse_bits(static_cast<uint32_t>(index))),
          hashed_(mix64(seed_ ^ (0xbf58476d1ce4e5b9ull * index))) {}

    Sample2 next2() {
        uint32_t c[2];
        next_point(2, c);
        return {to_unit_float(c[0]), to_unit_float(c[1])};
    }
    // The next dimension triple: the first three Sobol dimensions, shuffled
    // and scrambled as next2(), w refined by hashed bits below its 24. For a
    // light sample: w picks the emitter and (u, v) the point on it, so that
    // the passes that pick one emitter still spread their points evenly over
    // it (Cycles draws its light choice and position alike).
    Sample3 next3() {
        uint32_t c[3];
        next_point(3, c);
        return {to_unit_float(c[0]), to_unit_float(c[1]), fine(c[2])};
    }
    // The next five dimensions, one point: for the camera ray's jitter and the
    // first light sample where it lands, so that over a pixel's passes the light
    // points are stratified jointly with where in the pixel the ray went (the
    // receiver moves within the pixel; a soft spot's rim moves with it).
    Sample5 next5() {
        uint32_t c[5];
        next_point(5, c);
        return {{to_unit_float(c[0]), to_unit_float(c[1])}, {to_unit_float(c[2]), to_unit_float(c[3]), fine(c[4])}};
    }
    float next1() {
        hashed_ = mix64(hashed_);
        return to_unit_float(static_cast<uint32_t>(hashed_ >> 32));
    }

private:
    // `count` (2 to 5) coordinates of the next point: Sobol dimensions 0 ..
    // count - 1 of one shuffled index, each Owen-scrambled with its own seed.
    // (Owen-scrambled index: a shuffle per point; owen(x, s) = reverse(LK(reverse(x), s))
    // and Sobol dimension 0 is reverse(i), so the reversals fold together.)
    void next_point(int count, uint32_t* out) {
        uint64_t h = mix64(seed_ + 0x632be59bd9b4e019ull * (++dimension_pair_));
        uint32_t shuffled = reverse_bits(laine_karras_permutation(reversed_index_, static_cast<uint32_t>(h)));
        out[0] = reverse_bits(laine_karras_permutation(shuffled, static_cast<uint32_t>(h >> 32)));
        out[1] = reverse_bits(laine_karras_permutation(sobol_dimension1(shuffled, /*reversed=*/true),
                                                       static_cast<uint32_t>((h * 0xd1342543de82ef95ull) >> 32)));
        for (int d = 2; d < count; ++d)
            out[d] = owen_scramble(sobol_dimension(d, shuffled),
                                   static_cast<uint32_t>(mix64(h + static_cast<uint64_t>(d)) >> 32));
    }
    // 24 stratified bits refined by 29 hashed ones below them.
    double fine(uint32_t coarse) {
        hashed_ = mix64(hashed_);
        return (static_cast<double>(coarse >> 8) + static_cast<double>(hashed_ >> 35) * 0x1.0p-29) * 0x1.0p-24;
    }

    uint64_t seed_;
    uint32_t reversed_index_;
    uint64_t hashed_;  // state of the hashed stream
    uint32_t dimension_pair_ = 0;
};

}  // namespace appm
