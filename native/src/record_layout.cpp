#include "record_layout.h"

#include <cmath>
#include <cstring>
#include <stdexcept>

namespace appm {

namespace {

const char* table_noun(RecordTable table) {
    switch (table) {
        case RecordTable::Material: return "material";
        case RecordTable::Lobe: return "lobe";
        case RecordTable::Light: return "light";
        case RecordTable::Texture: return "texture";
        case RecordTable::Image: return "image";
        case RecordTable::Node: return "node";
        case RecordTable::None: break;
    }
    return "row";
}

std::string number(float v) { return std::to_string(v); }

}  // namespace

void validate_records(const char* table, const void* data, size_t count, size_t record_bytes,
                      const RecordField* fields, size_t field_count, const std::array<size_t, kRecordTables>& table_rows) {
    const auto* bytes = static_cast<const unsigned char*>(data);
    for (size_t f = 0; f < field_count; ++f) {
        const RecordField& field = fields[f];
        const std::string where = std::string(table) + "." + field.name + ": ";
        for (size_t i = 0; i < count; ++i) {
            const unsigned char* at = bytes + i * record_bytes + field.offset;
            for (size_t k = 0; k < field.count(); ++k) {
                const std::string row = "index " + std::to_string(i);
                if (field.type == 'f') {
                    float v;
                    std::memcpy(&v, at + 4 * k, 4);
                    if (!std::isfinite(v)) throw std::invalid_argument(where + row + " is not finite (" + number(v) + ")");
                    if (field.rule.kind == FieldRule::NonNegative && v < 0)
                        throw std::invalid_argument(where + row + " is negative (" + number(v) + ")");
                    if (field.rule.kind == FieldRule::Positive && !(v > 0))
                        throw std::invalid_argument(where + row + " must be positive (" + number(v) + ")");
                    if (field.rule.kind == FieldRule::Fraction && !(v >= 0 && v <= 1))
                        throw std::invalid_argument(where + row + " is " + number(v) + ", expected 0 to 1");
                    continue;
                }
                int32_t v;
                std::memcpy(&v, at + 4 * k, 4);
                if (field.rule.kind == FieldRule::Range && (v < field.rule.lowest || v > field.rule.highest))
                    throw std::invalid_argument(where + row + " is " + std::to_string(v) + ", expected " +
                                                std::to_string(field.rule.lowest) + " to " +
                                                std::to_string(field.rule.highest));
                if (field.rule.kind == FieldRule::Index) {
                    const size_t rows = table_rows[static_cast<int>(field.rule.table)];
                    const bool none = field.rule.none_allowed && v == -1;
                    if (!none && (v < 0 || static_cast<size_t>(v) >= rows))
                        throw std::invalid_argument(where + row + " refers to " + table_noun(field.rule.table) + " " +
                                                    std::to_string(v) + ", but there are only " +
                                                    std::to_string(rows) +
                                                    (field.rule.none_allowed ? " (-1: none)" : ""));
                }
            }
        }
    }
}

}  // namespace appm
