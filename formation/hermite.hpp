#pragma once
// Quintic Hermite interpolation on one interval: value, first and second derivative given
// at both ends, continuous up to the second derivative across intervals. The third
// derivative (jerk) is there for the body-rate feed-forward; it jumps at the knots.

namespace flockd::formation {

// Peaks of the rest-to-rest quintic over a distance d in a time T: speed 15/8 d/T,
// acceleration 10/sqrt(3) d/T^2. Durations that respect a speed or an acceleration
// limit follow from them.
inline constexpr double kQuinticPeakSpeed = 1.875;
inline constexpr double kQuinticPeakAccel = 5.773502691896258;

class Hermite5 {
 public:
  // u in [0, 1] across an interval of length h.
  explicit Hermite5(double u) {
    const double u2 = u * u, u3 = u2 * u, u4 = u3 * u, u5 = u4 * u;
    b_[0] = 1 - 10 * u3 + 15 * u4 - 6 * u5;
    b_[1] = u - 6 * u3 + 8 * u4 - 3 * u5;
    b_[2] = 0.5 * (u2 - 3 * u3 + 3 * u4 - u5);
    b_[3] = 10 * u3 - 15 * u4 + 6 * u5;
    b_[4] = -4 * u3 + 7 * u4 - 3 * u5;
    b_[5] = 0.5 * (u3 - 2 * u4 + u5);
    db_[0] = -30 * u2 + 60 * u3 - 30 * u4;
    db_[1] = 1 - 18 * u2 + 32 * u3 - 15 * u4;
    db_[2] = 0.5 * (2 * u - 9 * u2 + 12 * u3 - 5 * u4);
    db_[3] = 30 * u2 - 60 * u3 + 30 * u4;
    db_[4] = -12 * u2 + 28 * u3 - 15 * u4;
    db_[5] = 0.5 * (3 * u2 - 8 * u3 + 5 * u4);
    ddb_[0] = -60 * u + 180 * u2 - 120 * u3;
    ddb_[1] = -36 * u + 96 * u2 - 60 * u3;
    ddb_[2] = 0.5 * (2 - 18 * u + 36 * u2 - 20 * u3);
    ddb_[3] = 60 * u - 180 * u2 + 120 * u3;
    ddb_[4] = -24 * u + 84 * u2 - 60 * u3;
    ddb_[5] = 0.5 * (6 * u - 24 * u2 + 20 * u3);
    dddb_[0] = -60 + 360 * u - 360 * u2;
    dddb_[1] = -36 + 192 * u - 180 * u2;
    dddb_[2] = 0.5 * (-18 + 72 * u - 60 * u2);
    dddb_[3] = 60 - 360 * u + 360 * u2;
    dddb_[4] = -24 + 168 * u - 180 * u2;
    dddb_[5] = 0.5 * (6 - 48 * u + 60 * u2);
  }

  // T is double or an Eigen vector. Writes value p and its derivatives v, a in time.
  template <class T>
  void eval(const T& p0, const T& v0, const T& a0, const T& p1, const T& v1, const T& a1, double h,
            T& p, T& v, T& a) const {
    const double h2 = h * h;
    p = b_[0] * p0 + b_[1] * h * v0 + b_[2] * h2 * a0 + b_[3] * p1 + b_[4] * h * v1 +
        b_[5] * h2 * a1;
    v = (db_[0] * p0 + db_[1] * h * v0 + db_[2] * h2 * a0 + db_[3] * p1 + db_[4] * h * v1 +
         db_[5] * h2 * a1) /
        h;
    a = (ddb_[0] * p0 + ddb_[1] * h * v0 + ddb_[2] * h2 * a0 + ddb_[3] * p1 + ddb_[4] * h * v1 +
         ddb_[5] * h2 * a1) /
        h2;
  }

  // As eval, and the third derivative j.
  template <class T>
  void eval(const T& p0, const T& v0, const T& a0, const T& p1, const T& v1, const T& a1, double h,
            T& p, T& v, T& a, T& j) const {
    eval(p0, v0, a0, p1, v1, a1, h, p, v, a);
    const double h2 = h * h;
    j = (dddb_[0] * p0 + dddb_[1] * h * v0 + dddb_[2] * h2 * a0 + dddb_[3] * p1 +
         dddb_[4] * h * v1 + dddb_[5] * h2 * a1) /
        (h2 * h);
  }

 private:
  double b_[6], db_[6], ddb_[6], dddb_[6];
};

}  // namespace flockd::formation
