#pragma once
// Private: a forward-mode dual number carrying a value and its derivatives d/dx and d/dy, so
// that code written for a scalar type T gives, run once with T = Dual, a function and its
// gradient with respect to a 2-D position. The value part is computed with the operations the
// same code performs on doubles, so it equals the double instantiation's result to rounding
// (not always bit for bit: with FMA the compiler may contract the two differently). Comparisons
// look at the value only: at a branch or a min/max the derivative is that of the branch taken
// (one-sided where two branches meet).
#include <cmath>

namespace commfield::detail {

struct Dual {
  double v = 0.0, dx = 0.0, dy = 0.0;
  Dual() = default;
  Dual(double value) : v(value) {}  // NOLINT: a constant converts implicitly
  Dual(double value, double gx, double gy) : v(value), dx(gx), dy(gy) {}

  Dual& operator+=(const Dual& b) { return *this = Dual(v + b.v, dx + b.dx, dy + b.dy); }
  Dual& operator-=(const Dual& b) { return *this = Dual(v - b.v, dx - b.dx, dy - b.dy); }
  Dual& operator*=(const Dual& b) {
    return *this = Dual(v * b.v, dx * b.v + v * b.dx, dy * b.v + v * b.dy);
  }
};

inline double value(double a) { return a; }
inline double value(const Dual& a) { return a.v; }

inline Dual operator-(const Dual& a) { return {-a.v, -a.dx, -a.dy}; }
inline Dual operator+(const Dual& a, const Dual& b) {
  return {a.v + b.v, a.dx + b.dx, a.dy + b.dy};
}
inline Dual operator+(const Dual& a, double b) { return {a.v + b, a.dx, a.dy}; }
inline Dual operator+(double a, const Dual& b) { return {a + b.v, b.dx, b.dy}; }
inline Dual operator-(const Dual& a, const Dual& b) {
  return {a.v - b.v, a.dx - b.dx, a.dy - b.dy};
}
inline Dual operator-(const Dual& a, double b) { return {a.v - b, a.dx, a.dy}; }
inline Dual operator-(double a, const Dual& b) { return {a - b.v, -b.dx, -b.dy}; }
inline Dual operator*(const Dual& a, const Dual& b) {
  return {a.v * b.v, a.dx * b.v + a.v * b.dx, a.dy * b.v + a.v * b.dy};
}
inline Dual operator*(const Dual& a, double b) { return {a.v * b, a.dx * b, a.dy * b}; }
inline Dual operator*(double a, const Dual& b) { return {a * b.v, a * b.dx, a * b.dy}; }
inline Dual operator/(const Dual& a, const Dual& b) {
  const double q = a.v / b.v;
  return {q, (a.dx - q * b.dx) / b.v, (a.dy - q * b.dy) / b.v};
}
inline Dual operator/(const Dual& a, double b) { return {a.v / b, a.dx / b, a.dy / b}; }
inline Dual operator/(double a, const Dual& b) {
  const double q = a / b.v;
  return {q, -q * b.dx / b.v, -q * b.dy / b.v};
}

inline bool operator<(const Dual& a, const Dual& b) { return a.v < b.v; }
inline bool operator>(const Dual& a, const Dual& b) { return a.v > b.v; }
inline bool operator<=(const Dual& a, const Dual& b) { return a.v <= b.v; }
inline bool operator>=(const Dual& a, const Dual& b) { return a.v >= b.v; }
inline bool operator==(const Dual& a, const Dual& b) { return a.v == b.v; }
inline bool operator!=(const Dual& a, const Dual& b) { return a.v != b.v; }

inline Dual sqrt(const Dual& a) {
  const double r = std::sqrt(a.v);
  return {r, a.dx / (2.0 * r), a.dy / (2.0 * r)};
}
inline Dual exp(const Dual& a) {
  const double e = std::exp(a.v);
  return {e, e * a.dx, e * a.dy};
}
inline Dual log10(const Dual& a) {
  const double k = 1.0 / (a.v * 2.302585092994046);  // d log10(u) = du / (u ln 10)
  return {std::log10(a.v), k * a.dx, k * a.dy};
}
inline Dual abs(const Dual& a) {
  const double s = a.v < 0.0 ? -1.0 : 1.0;
  return {std::abs(a.v), s * a.dx, s * a.dy};
}
inline Dual hypot(const Dual& a, const Dual& b) {
  const double h = std::hypot(a.v, b.v);
  return {h, (a.v * a.dx + b.v * b.dx) / h, (a.v * a.dy + b.v * b.dy) / h};
}

}  // namespace commfield::detail
