// What every binding file shares: the array types, shape checks, numpy
// results, and the scene records' bytes. Shapes and dtypes are normalised by
// the Python package (checked_array.py, records.py) before they reach the
// bindings; these checks guard the C++ side against a direct caller.
#pragma once
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/array.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/vector.h>

#include <cstring>
#include <initializer_list>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "../scene_records.h"
#include "../vec3.h"

namespace appm::bindings {

namespace nb = nanobind;

template <typename T>
using Array = nb::ndarray<const T, nb::c_contig, nb::device::cpu>;
template <typename T>
using OutArray = nb::ndarray<T, nb::c_contig, nb::device::cpu>;

// Checks rows x width of an array and returns its rows.
template <typename T>
size_t rows_of(const char* name, const Array<T>& a, std::initializer_list<size_t> trailing) {
    if (a.ndim() != 1 + trailing.size())
        throw std::invalid_argument(std::string(name) + ": expected " + std::to_string(1 + trailing.size()) +
                                    " dimensions, got " + std::to_string(a.ndim()));
    size_t axis = 1;
    for (size_t t : trailing) {
        if (a.shape(axis) != t)
            throw std::invalid_argument(std::string(name) + ": axis " + std::to_string(axis) + " must have size " +
                                        std::to_string(t) + ", got " + std::to_string(a.shape(axis)));
        ++axis;
    }
    return a.shape(0);
}

template <typename T>
void require_rows(const char* name, const Array<T>& a, size_t rows, std::initializer_list<size_t> trailing) {
    size_t got = rows_of(name, a, trailing);
    if (got != rows)
        throw std::invalid_argument(std::string(name) + ": expected " + std::to_string(rows) + " rows, got " +
                                    std::to_string(got));
}

template <typename T>
nb::ndarray<nb::numpy, T> to_numpy(std::vector<T>&& values, std::initializer_list<size_t> shape) {
    auto* heap = new std::vector<T>(std::move(values));
    nb::capsule owner(heap, [](void* p) noexcept { delete static_cast<std::vector<T>*>(p); });
    return nb::ndarray<nb::numpy, T>(heap->data(), shape.size(), shape.begin(), owner);
}

inline Vec3 to_vec3(std::tuple<float, float, float> v) { return {std::get<0>(v), std::get<1>(v), std::get<2>(v)}; }

inline Vec3 unit_normal(std::tuple<float, float, float> normal) {
    Vec3 n = to_vec3(normal);
    if (!(length(n) > 0) || !std::isfinite(length(n))) throw std::invalid_argument("normal must be a finite non-zero vector");
    return normalize(n);
}

// The data of an optional array of `rows` rows, checked as require_rows; null when absent.
template <typename T>
const T* optional_rows(const char* name, const std::optional<Array<T>>& a, size_t rows,
                       std::initializer_list<size_t> trailing) {
    if (!a) return nullptr;
    require_rows(name, *a, rows, trailing);
    return a->data();
}

// The records in a table's bytes (the Python package passes a structured
// array of the record's dtype viewed as uint8).
template <typename Record>
std::vector<Record> records_of(const Array<uint8_t>& bytes) {
    const char* table = RecordLayout<Record>::table;
    if (bytes.ndim() != 1 || bytes.shape(0) % sizeof(Record) != 0)
        throw std::invalid_argument(std::string(table) + ": expected whole " + RecordLayout<Record>::name +
                                    " records of " + std::to_string(sizeof(Record)) + " bytes");
    std::vector<Record> rows(bytes.shape(0) / sizeof(Record));
    if (!rows.empty()) std::memcpy(rows.data(), bytes.data(), rows.size() * sizeof(Record));
    return rows;
}

// The three parts of the module (bindings/*.cpp): the scene and its records,
// the camera, settings and renderer, and the test-only submodule.
void bind_scene(nb::module_& m);
void bind_renderer(nb::module_& m);
void bind_testing(nb::module_& m);

}  // namespace appm::bindings
