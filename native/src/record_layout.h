// Records that cross the Python boundary: plain structs of 4-byte fields
// (float32 and int32, scalars or fixed arrays), each described once by a table
// of its fields. The Python package builds its numpy dtypes, defaults and
// documentation from these tables (bindings: record_layouts), and the scene
// validates every record against them, so that a field is declared in one
// place and checked by the rule written next to it.
#pragma once
#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <type_traits>

namespace appm {

// The record tables of a scene, for fields that index another table.
enum class RecordTable : int { None, Material, Lobe, Light, Texture, Image, Node };
constexpr size_t kRecordTables = 7;

// What a field's values must be, besides finite (every float is).
struct FieldRule {
    enum Kind : int { Any, NonNegative, Positive, Range, Index, Fraction } kind = Any;
    int lowest = 0, highest = 0;           // Range: inclusive
    RecordTable table = RecordTable::None;  // Index: a row of that table, or -1 when none_allowed
    bool none_allowed = false;
};
constexpr FieldRule any() { return {}; }
constexpr FieldRule non_negative() { return {FieldRule::NonNegative}; }
constexpr FieldRule positive() { return {FieldRule::Positive}; }
constexpr FieldRule one_of(int lowest, int highest) { return {FieldRule::Range, lowest, highest}; }
constexpr FieldRule flag() { return one_of(0, 1); }
constexpr FieldRule non_negative_int() { return {FieldRule::Range, 0, 1 << 30}; }
constexpr FieldRule fraction() { return {FieldRule::Fraction}; }  // a float in [0, 1]
constexpr FieldRule index_of(RecordTable table) { return {FieldRule::Index, 0, 0, table, false}; }
constexpr FieldRule index_or_none(RecordTable table) { return {FieldRule::Index, 0, 0, table, true}; }

struct RecordField {
    const char* name;
    size_t offset;     // bytes from the record's start
    char type;         // 'f' float32, 'i' int32
    size_t rows, columns;  // shape: (1, 1) a scalar, (n, 1) an array of n, (n, m) a matrix
    FieldRule rule;
    const char* doc;
    constexpr size_t count() const { return rows * columns; }
};

template <typename Member>
constexpr RecordField record_field(const char* name, size_t offset, FieldRule rule, const char* doc) {
    using Element = std::remove_all_extents_t<Member>;
    static_assert(std::is_same_v<Element, float> || std::is_same_v<Element, int32_t>,
                  "record fields are float32 or int32 (4 bytes: a record has no padding)");
    constexpr size_t rows = std::rank_v<Member> >= 1 ? std::extent_v<Member, 0> : 1;
    constexpr size_t columns = std::rank_v<Member> >= 2 ? std::extent_v<Member, 1> : 1;
    return {name, offset, std::is_same_v<Element, float> ? 'f' : 'i', rows, columns, rule, doc};
}

// One line of a record's field table: the member, its rule and what it means.
#define APPM_FIELD(Record, member, rule, doc) \
    ::appm::record_field<decltype(Record::member)>(#member, offsetof(Record, member), rule, doc)

// Whether a field table lists every member once, in order, with nothing
// between them: adding a member without its table line fails to compile.
template <typename Record, size_t N>
constexpr bool covers_record(const std::array<RecordField, N>& fields) {
    size_t end = 0;
    for (const RecordField& f : fields) {
        if (f.offset != end) return false;
        end += 4 * f.count();
    }
    return end == sizeof(Record);
}

// Checks `count` records at `data` against their table; throws
// std::invalid_argument naming "<table>.<field>", the first bad index and why.
// table_rows gives each RecordTable's row count for Index rules.
void validate_records(const char* table, const void* data, size_t count, size_t record_bytes,
                      const RecordField* fields, size_t field_count,
                      const std::array<size_t, kRecordTables>& table_rows);

// Each record type's field table, specialised next to the record (scene_records.h):
// `static constexpr std::array<RecordField, N> fields`, `name` (the Python kind) and
// `table` (its Python keyword, as errors name it).
template <typename Record>
struct RecordLayout;

template <typename Record>
void validate_records(const Record* data, size_t count, const std::array<size_t, kRecordTables>& table_rows) {
    using Layout = RecordLayout<Record>;
    validate_records(Layout::table, data, count, sizeof(Record), Layout::fields.data(), Layout::fields.size(),
                     table_rows);
}

}  // namespace appm
