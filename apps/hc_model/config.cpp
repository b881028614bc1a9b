#include "config.hpp"

#include <cmath>
#include <string>

#include <nlohmann/json.hpp>

#include "hc/app/args.hpp"
#include "hc/app/text.hpp"

namespace hc::inspect {

namespace {

using Json = nlohmann::ordered_json;

// A SAX pass over the text before it is parsed into a DOM: the DOM parser (without
// exceptions) says only that the text is malformed, this says where and why, and
// it sees the keys of the top-level object that the DOM would silently merge.
class CheckingSax : public nlohmann::json_sax<Json> {
 public:
  bool null() override { return true; }
  bool boolean(bool) override { return true; }
  bool number_integer(number_integer_t) override { return true; }
  bool number_unsigned(number_unsigned_t) override { return true; }
  bool number_float(number_float_t, const string_t&) override { return true; }
  bool string(string_t&) override { return true; }
  bool binary(binary_t&) override { return true; }
  bool start_object(std::size_t) override {
    ++depth_;
    return true;
  }
  bool key(string_t& k) override {
    if (depth_ != 1) return true;
    key_ = k;
    for (const std::string& seen : keys_) {
      if (seen == k) {
        duplicate_ = k;
        return false;
      }
    }
    keys_.push_back(k);
    return true;
  }
  bool end_object() override {
    --depth_;
    return true;
  }
  bool start_array(std::size_t) override {
    ++depth_;
    return true;
  }
  bool end_array() override {
    --depth_;
    return true;
  }
  bool parse_error(std::size_t, const std::string& last_token,
                   const nlohmann::detail::exception& ex) override {
    if (ex.id == kNumberOverflow) {
      // a number is always inside the value of the last top-level key, if any
      error_ = (depth_ >= 1 && !key_.empty() ? "joint '" + key_ + "': " : std::string()) +
               "the number " + last_token + " is not a finite number (beyond a double's range)";
      overflow_ = true;
      return false;
    }
    error_ = ex.what();
    // "[json.exception.parse_error.101] parse error at line 1, ..." -> "parse error at ..."
    if (error_.starts_with("[json.exception.")) {
      const std::size_t end = error_.find("] ");
      if (end != std::string::npos) error_.erase(0, end + 2);
    }
    return false;
  }

  const std::string& error() const noexcept { return error_; }
  const std::string& duplicate() const noexcept { return duplicate_; }
  bool overflow() const noexcept { return overflow_; }

 private:
  static constexpr int kNumberOverflow = 406;  // out_of_range.406
  int depth_ = 0;
  bool overflow_ = false;
  std::string key_;  // the last key of the top-level object
  std::vector<std::string> keys_;
  std::string duplicate_;
  std::string error_;
};

Error qError(const std::string& message) { return app::usageError("option --q: " + message); }

std::string describe(const Json& v) {
  if (v.is_array()) return "an array of " + std::to_string(v.size());
  if (v.is_number()) return "a number";
  if (v.is_object()) return "an object";
  if (v.is_string()) return "a string";
  if (v.is_boolean()) return "a boolean";
  if (v.is_null()) return "null";
  return v.type_name();
}

// The numbers of `v` (a number or an array of numbers), all finite.
Expected<std::vector<double>> numbers(const std::string& where, const Json& v) {
  std::vector<double> out;
  const auto take = [&](const Json& x, const std::string& at) -> Expected<void> {
    if (!x.is_number())
      return fail(qError(where + ": " + at + " is " + describe(x) + ", not a number"));
    const double d = x.get<double>();
    if (!std::isfinite(d)) return fail(qError(where + ": " + at + " is not a finite number"));
    out.push_back(d);
    return {};
  };
  if (v.is_array()) {
    for (std::size_t k = 0; k < v.size(); ++k) {
      if (auto t = take(v[k], "element " + std::to_string(k)); !t) return fail(t.error());
    }
  } else if (auto t = take(v, "the value"); !t) {
    return fail(t.error());
  }
  return out;
}

// A unit quaternion from 4 numbers [x, y, z, w] or a rotation vector of 3, the
// ranges checked on what was given: a rotation vector whose norm does not fit a
// double's square would turn into NaN, and a quaternion of a denormal norm into
// whatever its rounding says (a 180° flip for [0, 0, 0, 1e-320]).
Expected<sim::Quat> rotation(const std::string& where, const double* c, std::size_t n) {
  if (n == 3) {
    const sim::Vec3 w(c[0], c[1], c[2]);
    const double angle = w.stableNorm();
    if (!(angle <= kMaxRotationVectorRad)) {
      return fail(qError(where + app::strPrintf(": the rotation vector [%g, %g, %g] has norm %g "
                                                "rad, beyond %g rad",
                                                c[0], c[1], c[2], angle, kMaxRotationVectorRad)));
    }
    return sim::expQuat(w);
  }
  sim::Quat r(c[3], c[0], c[1], c[2]);          // Eigen: (w, x, y, z)
  const double norm = r.coeffs().stableNorm();  // no overflow for huge finite values
  if (!(norm > 0.0)) {
    return fail(qError(where + ": the quaternion [x, y, z, w] is zero (it has no rotation)"));
  }
  if (!(norm >= kMinQuaternionNorm)) {
    return fail(qError(where + app::strPrintf(": the quaternion [%g, %g, %g, %g] has norm %g, "
                                              "below %g (the smallest normal double): too "
                                              "small to give a direction",
                                              c[0], c[1], c[2], c[3], norm, kMinQuaternionNorm)));
  }
  r.coeffs() /= norm;
  return r;
}

// |v| <= kMaxJointValue for each of `n` values (revolute, prismatic, free xyz).
Expected<void> inRange(const std::string& where, const double* v, std::size_t n, const char* unit) {
  for (std::size_t k = 0; k < n; ++k) {
    if (!(std::abs(v[k]) <= kMaxJointValue)) {
      return fail(qError(
          where + app::strPrintf(": %g %s is beyond ±%g %s", v[k], unit, kMaxJointValue, unit)));
    }
  }
  return {};
}

}  // namespace

Expected<Configuration> parseConfiguration(const sim::Model& model, std::string_view json_text) {
  CheckingSax sax;
  const bool well_formed = Json::sax_parse(json_text, &sax);
  if (!sax.duplicate().empty()) {
    return fail(qError("joint '" + sax.duplicate() + "' is given twice"));
  }
  if (!well_formed && sax.overflow()) return fail(qError(sax.error()));
  if (!well_formed) {
    return fail(qError("malformed JSON: " + (sax.error().empty() ? "parse error" : sax.error())));
  }
  const Json values = Json::parse(json_text, nullptr, /*allow_exceptions=*/false);
  if (values.is_discarded()) return fail(qError("malformed JSON"));
  if (!values.is_object()) {
    return fail(qError("expected a JSON object {\"joint\": value, ...}, got " + describe(values)));
  }

  Configuration out;
  model.neutral(out.q);
  for (const auto& [name, value] : values.items()) {
    const auto j = model.findJoint(name);
    if (!j || *j == 0) {
      return fail(qError("unknown joint '" + name + "' ('hc-model info' lists the joints)"));
    }
    const sim::JointType type = model.joint_type[*j];
    const std::string where = "joint '" + name + "' (" + sim::jointTypeName(type) + ")";
    if (type == sim::JointType::kFixed) {
      return fail(qError(where + " has no coordinates: it takes no value"));
    }
    const auto shape_error = [&](const char* expected) {
      return fail(qError(where + ": expected " + expected + ", got " + describe(value)));
    };
    const bool scalar = type == sim::JointType::kRevolute || type == sim::JointType::kPrismatic;
    if (scalar && !value.is_number()) {
      return shape_error(type == sim::JointType::kRevolute ? "a number [rad]" : "a number [m]");
    }
    if (type == sim::JointType::kSpherical &&
        !(value.is_array() && (value.size() == 4 || value.size() == 3))) {
      return shape_error("an array of 4 (quaternion [x, y, z, w]) or 3 (rotation vector [rad])");
    }
    if (type == sim::JointType::kFree &&
        !(value.is_array() && (value.size() == 7 || value.size() == 6))) {
      return shape_error(
          "an array of 7 ([x, y, z, qx, qy, qz, qw]) or 6 ([x, y, z, rx, ry, rz], a rotation "
          "vector [rad])");
    }
    auto c = numbers(where, value);
    if (!c) return fail(c.error());
    const int iq = model.idx_q[*j];
    switch (type) {
      case sim::JointType::kFixed:
        break;
      case sim::JointType::kRevolute:
      case sim::JointType::kPrismatic: {
        const double x = c->front();
        if (auto r = inRange(where, &x, 1, type == sim::JointType::kRevolute ? "rad" : "m"); !r) {
          return fail(r.error());
        }
        out.q[iq] = x;
        const sim::JointLimits& lim = model.limits[*j];
        if (lim.has_position && (x < lim.lower || x > lim.upper)) {
          const char* unit = type == sim::JointType::kRevolute ? "rad" : "m";
          out.notes.push_back(app::strPrintf("joint '%s' = %g %s is beyond its limits [%g, %g] %s",
                                             name.c_str(), x, unit, lim.lower, lim.upper, unit));
        }
        break;
      }
      case sim::JointType::kSpherical: {
        auto r = rotation(where, c->data(), c->size());
        if (!r) return fail(r.error());
        out.q.segment<4>(iq) = r->coeffs();  // Eigen's coeffs() are [x, y, z, w], as q
        const double max_angle = model.limits[*j].max_angle_rad;
        const double angle = 2.0 * std::atan2(r->vec().norm(), std::abs(r->w()));  // in [0, pi]
        if (max_angle > 0.0 && angle > max_angle) {
          out.notes.push_back(
              app::strPrintf("joint '%s' is rotated by %g rad, beyond its limit %g rad",
                             name.c_str(), angle, max_angle));
        }
        break;
      }
      case sim::JointType::kFree: {
        if (auto r = inRange(where, c->data(), 3, "m"); !r) return fail(r.error());
        out.q.segment<3>(iq) = sim::Vec3((*c)[0], (*c)[1], (*c)[2]);
        auto r = rotation(where, c->data() + 3, c->size() - 3);
        if (!r) return fail(r.error());
        out.q.segment<4>(iq + 3) = r->coeffs();
        break;
      }
    }
  }
  return out;
}

Expected<std::vector<std::size_t>> resolveFrames(const sim::Model& model,
                                                 const std::vector<std::string>& names) {
  std::vector<std::size_t> frames;
  if (names.empty()) {
    for (std::size_t f = 0; f < model.nframes(); ++f) frames.push_back(f);
    return frames;
  }
  for (const std::string& n : names) {
    const auto f = model.findFrame(n);
    if (!f) {
      return fail(app::usageError("option --frames: unknown frame '" + n +
                                  "' ('hc-model info' lists the frames)"));
    }
    frames.push_back(*f);
  }
  return frames;
}

}  // namespace hc::inspect
